"""The policy's configuration: typed dataclasses, read from YAML and validated where built.

:class:`PolicyConfig` (a model YAML, ``conf/model/*.yaml``) says what the policy is: the
three networks (each a :class:`~riemann.nn.BackboneConfig`), ``r1``, ``r2``, the
pre-processing and the output options. :class:`LossConfig` (a recipe's ``model.loss``)
says what it learns from. Both are built by :func:`build_config`, which checks every
value against the field's declared type, so an unknown key, a wrong type or an
out-of-range value is an error that names the file and the field.
"""

from __future__ import annotations

import copy
import dataclasses
import types
import typing
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from riemann.data.pointcloud import PreprocessConfig
from riemann.nn import BACKBONES, BackboneConfig

CONF_DIR = Path(__file__).resolve().parent.parent.parent / "conf"

# Options that have been removed, with the only value they may still carry (the one whose
# behaviour is now the code's): a checkpoint written before their removal still loads.
RETIRED_OPTIONS = {"offset": False}


@dataclass(frozen=True)
class PolicyConfig:
    """Everything needed to build a :class:`~riemann.policy.RiEMannPolicy`.

    ``anchor``: phi and psi1 aim at the cloud point nearest the target and the translation
    adds a constant offset fixed in the gripper frame (targets off the cloud, such as a
    place stage's hand). ``orientation_roi``: the centre of psi2's ROI at inference, phi's
    point (``saliency``, the paper) or psi1's translation (``translation``, ours; see
    :mod:`riemann.policy.model`). ``saliency_peak``: at inference phi's point is the softmax
    mean over the points within this many metres of its top-scoring point (the paper
    centres B_ROI on "the point with the highest value"; the local mean keeps it off the
    voxel grid); None: over the whole cloud (the authors' code), which a fifth of the mass
    on distractors pulls 18-20 cm off the target.
    """

    saliency: BackboneConfig = field(default_factory=BackboneConfig)
    translation: BackboneConfig = field(default_factory=BackboneConfig)
    orientation: BackboneConfig = field(default_factory=BackboneConfig)
    r1: float = 0.2
    r2: float = 0.02
    backbone: str = "tp"  # a name in riemann.nn.BACKBONES
    direction: bool = False
    anchor: bool = False
    orientation_roi: Literal["saliency", "translation"] = "saliency"
    min_roi_points: int = 16
    saliency_peak: float | None = None
    preprocess: PreprocessConfig = field(default_factory=PreprocessConfig)

    def __post_init__(self) -> None:
        if not 0 < self.r2 <= self.r1:
            raise ValueError(f"need 0 < r2 <= r1, got r1={self.r1}, r2={self.r2}")
        if self.saliency_peak is not None and self.saliency_peak <= 0:
            raise ValueError(f"saliency_peak must be positive or null, got {self.saliency_peak}")
        if self.min_roi_points < 1:
            raise ValueError(f"min_roi_points must be >= 1, got {self.min_roi_points}")
        if self.backbone not in BACKBONES:
            raise ValueError(f"backbone must be one of {sorted(BACKBONES)}, got {self.backbone!r}")

    policy_name = "riemann"  # the class it configures, in riemann.policy.POLICIES

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "model config") -> PolicyConfig:
        """Build from a plain dict (as read from YAML); errors name ``source`` and the key."""
        if not isinstance(data, dict):
            raise ValueError(f"{source}: expected a mapping, got {type(data).__name__}")
        return build_config(cls, _without_retired(data, source), source)

    @classmethod
    def from_yaml(cls, path: str | Path, overrides: dict[str, Any] | None = None) -> PolicyConfig:
        """Read a model YAML, deep-merge ``overrides`` (same shape) into it, validate."""
        path = resolve_config_path(path)
        with open(path) as f:
            data = yaml.safe_load(f) or {}
        if not isinstance(data, dict):
            raise ValueError(f"{path}: expected a mapping at the top level")
        return cls.from_dict(deep_merge(data, overrides or {}), source=str(path))


@dataclass(frozen=True)
class LossConfig:
    """Weights of Algorithm 1's loss and of the dense terms added to it (0 turns one off).

    ``total = MSE(saliency) + MSE(translation) + axis_weight * (MSE(axes) [+ MSE(dir)]
    + axis_field_weight * axis field) + heatmap_weight * phi's heat map +
    translation_heatmap_weight * psi1's heat map``; the heat maps are Gaussians of width
    ``heatmap_sigma`` metres (:mod:`riemann.policy.loss`).
    """

    axis_weight: float = 0.1
    heatmap_weight: float = 0.0
    heatmap_sigma: float = 0.01
    translation_heatmap_weight: float = 0.0
    axis_field_weight: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if getattr(self, f.name) < 0:
                raise ValueError(f"loss {f.name} must be >= 0, got {getattr(self, f.name)}")
        if self.heatmap_sigma == 0:
            raise ValueError("loss heatmap_sigma must be positive, got 0")


def _without_retired(data: dict[str, Any], source: str) -> dict[str, Any]:
    out = dict(data)
    for key, only in RETIRED_OPTIONS.items():
        if key in out and out.pop(key) != only:
            raise ValueError(
                f"{source}: option {key!r} was removed; only {key}: {only} is accepted "
                "(the behaviour the code keeps)"
            )
    return out


def resolve_config_path(path: str | Path) -> Path:
    """``path`` as given, else relative to the repository's ``conf/`` folder."""
    p = Path(path)
    if p.exists():
        return p
    for candidate in (CONF_DIR / p, CONF_DIR.parent / p):
        if candidate.exists():
            return candidate
    raise FileNotFoundError(f"config file not found: {path} (also looked in {CONF_DIR})")


def deep_merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``base`` with ``overrides`` merged in, recursively for nested mappings."""
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def build_config(cls: type, data: dict[str, Any], where: str):
    """An instance of the dataclass ``cls`` from ``data``, every value checked against its
    field's type (nested dataclasses, tuples, unions with None, literals, scalars)."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; expected some of {sorted(names)}")
    kwargs = {name: _coerce(value, hints[name], f"{where}: {name}") for name, value in data.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: {e}") from e


def _coerce(value: Any, kind: Any, where: str) -> Any:
    """``value`` as the type ``kind``, or a ValueError that says what was expected."""
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if dataclasses.is_dataclass(kind):
        if not isinstance(value, dict):
            raise ValueError(f"{where} must be a mapping, got {value!r}")
        return build_config(kind, value, where)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _coerce(value, inner, where)
    if origin is Literal:
        if value not in args:
            raise ValueError(f"{where} must be one of {list(args)}, got {value!r}")
        return value
    if origin is tuple:
        if not (isinstance(value, list | tuple) and len(value) == len(args)):
            raise ValueError(f"{where} must be a list of {len(args)} values, got {value!r}")
        return tuple(
            _coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if kind is bool and isinstance(value, bool):
        return value
    if kind is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    if kind is str and isinstance(value, str):
        return value
    if kind not in (bool, int, float, str):
        raise TypeError(f"{where}: build_config cannot read fields of type {kind!r}")
    raise ValueError(f"{where} must be {kind.__name__}, got {value!r} ({type(value).__name__})")
