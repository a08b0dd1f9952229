"""The policies: RiEMann (its configuration, its three steps, its loss) and the
non-equivariant PointNet++ baseline, behind one contract.

- :mod:`riemann.policy.contract`: :class:`ScenePolicy`, what every policy answers;
- :mod:`riemann.policy.config`: :class:`PolicyConfig` (a model YAML) and :class:`LossConfig`;
- :mod:`riemann.policy.model`: :class:`RiEMannPolicy` (locate, translate, orient);
- :mod:`riemann.policy.output`: :class:`PolicyOutput` and :class:`TeacherForcing`;
- :mod:`riemann.policy.loss`: Algorithm 1's loss and its dense terms;
- :mod:`riemann.policy.segments`: the per-cloud reductions the steps are made of;
- :mod:`riemann.policy.baseline`: :class:`PointNetPolicy`, the baseline row of the tables.

A model YAML's ``policy`` key (absent: ``riemann``) and a checkpoint's name the class
(:data:`POLICIES`); :func:`policy_from_yaml` and :func:`load_policy` read either.

Pre-processing (crop, voxel grid, point budget) is the data layer's
(:func:`riemann.data.pointcloud.preprocess_cloud`), configured by the policy's
``preprocess`` section, so that demos and the simulator share it without the networks.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
import yaml

from riemann.policy.baseline import BaselineConfig, PointNetPolicy
from riemann.policy.config import LossConfig, PolicyConfig, deep_merge, resolve_config_path
from riemann.policy.contract import ScenePolicy
from riemann.policy.loss import policy_loss
from riemann.policy.model import RiEMannPolicy
from riemann.policy.output import PolicyOutput, TeacherForcing

POLICIES: dict[str, type[ScenePolicy]] = {cls.name: cls for cls in (RiEMannPolicy, PointNetPolicy)}


def policy_class(name: Any, source: str) -> type[ScenePolicy]:
    """The class a ``policy`` key names; the error names ``source`` and the choices."""
    if name not in POLICIES:
        raise ValueError(f"{source}: policy must be one of {sorted(POLICIES)}, got {name!r}")
    return POLICIES[name]


def policy_config_from_yaml(
    path: str | Path, overrides: dict[str, Any] | None = None
) -> PolicyConfig | BaselineConfig:
    """The configuration a model YAML (with ``overrides`` merged in) describes, of the
    class its ``policy`` key names (absent: RiEMann's :class:`PolicyConfig`)."""
    path = resolve_config_path(path)
    data = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level")
    data = deep_merge(data, overrides or {})
    cls = policy_class(data.pop("policy", RiEMannPolicy.name), str(path))
    return cls.config_class.from_dict(data, source=str(path))


def policy_from_yaml(path: str | Path, overrides: dict[str, Any] | None = None) -> ScenePolicy:
    """An untrained policy of the class the model YAML's ``policy`` key names."""
    config = policy_config_from_yaml(path, overrides)
    return POLICIES[config.policy_name](config)


def policy_from_checkpoint(ckpt: dict[str, Any], source: str = "checkpoint") -> ScenePolicy:
    """A trained policy from a loaded checkpoint dict (written before the ``policy`` key
    existed: RiEMann); errors name ``source``."""
    if not isinstance(ckpt, dict):
        raise ValueError(f"{source}: not a training checkpoint (a {type(ckpt).__name__})")
    cls = policy_class(ckpt.get("policy", RiEMannPolicy.name), source)
    return cls.from_checkpoint(ckpt, source)


def load_policy(checkpoint_path: str | Path, map_location: str = "cpu") -> ScenePolicy:
    """A trained policy, of whichever class, from a training checkpoint file."""
    ckpt = torch.load(checkpoint_path, map_location=map_location, weights_only=True)
    return policy_from_checkpoint(ckpt, str(checkpoint_path))


__all__ = [
    "POLICIES",
    "BaselineConfig",
    "LossConfig",
    "PointNetPolicy",
    "ScenePolicy",
    "PolicyConfig",
    "PolicyOutput",
    "RiEMannPolicy",
    "TeacherForcing",
    "load_policy",
    "policy_class",
    "policy_config_from_yaml",
    "policy_from_checkpoint",
    "policy_from_yaml",
    "policy_loss",
]
