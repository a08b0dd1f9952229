"""What every policy is, whatever its networks: the contract the simulator, the server,
the evaluation and the training module rely on.

A policy is a :class:`torch.nn.Module` with a ``config`` (whose ``preprocess`` section
says how a raw scene is cropped, voxelised and sampled), a ``forward`` on clouds that
returns translation, rotation, pose, direction and its heat map's point, and:

- ``predict(xyz, rgb, turns)`` on one raw numpy scene (here, shared);
- ``training_loss``, ``calibrate`` and ``parameter_groups`` for
  :class:`riemann.module.RiEMannModule` (declared here, given by each policy);
- ``from_checkpoint(ckpt, source)`` and class attributes ``name`` (the ``policy`` key of
  model YAMLs and checkpoints), ``config_class`` and ``teacher_forcing`` (whether its steps
  can be given true inputs, for diagnostics).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import torch
from torch import nn

from riemann.data.batch import check_cloud
from riemann.data.pointcloud import crop_to_cube, preprocess_cloud
from riemann.policy.config import LossConfig
from riemann.policy.turns import average_turns, scene_turns, turn


class ScenePolicy(nn.Module):
    """The shared half of the contract: pre-processing and prediction on a raw scene."""

    name: str
    config_class: type
    teacher_forcing: bool = False

    @classmethod
    def from_checkpoint(cls, ckpt: dict[str, Any], source: str = "checkpoint") -> ScenePolicy:
        """A trained policy from a loaded checkpoint dict (it carries its own
        configuration); errors name ``source``."""
        try:
            config = cls.config_class.from_dict(ckpt["policy_config"], source=source)
            state = ckpt["state_dict"]
        except (KeyError, TypeError) as e:
            raise ValueError(f"{source}: not a RiEMann training checkpoint ({e})") from e
        policy = cls(config)
        prefix = "policy."
        weights = {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
        policy.load_state_dict(policy.upgrade_weights(weights))
        return policy.eval()

    def training_loss(
        self,
        batch: dict[str, Any],
        loss: LossConfig,
        position_only: bool = False,
        roi_jitter: float = 0.0,
        pool_jitter: float = 0.0,
    ) -> dict[str, torch.Tensor]:
        """The loss terms of one training batch (``"total"`` is minimised); the orientation
        terms are dropped while ``position_only``."""
        raise NotImplementedError(f"{type(self).__name__} does not define its training loss")

    def calibrate(self, xyz: list[torch.Tensor], pose: torch.Tensor) -> None:
        """Constants of the task set from the training demos (clouds ``xyz``, target poses
        ``pose`` (B, 4, 4)) before the first step; by default there are none."""

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """The parameters by the learning rate they take (``lr_<name>`` of the module)."""
        raise NotImplementedError(f"{type(self).__name__} does not group its parameters")

    def upgrade_weights(self, weights: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Weights of a checkpoint written by an older version, as this one loads them."""
        return weights

    def preprocess(self, xyz: np.ndarray, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Crop, voxel grid and point budget of the configuration, on one raw scene."""
        return preprocess_cloud(
            np.asarray(xyz, dtype=np.float64),
            np.asarray(rgb, dtype=np.float64),
            self.config.preprocess,
        )

    @torch.no_grad()
    def predict(
        self, xyz: np.ndarray, rgb: np.ndarray, turns: int = 1
    ) -> dict[str, np.ndarray | None]:
        """Pose (4x4), direction ((3,) or None) and the heat map's point ((3,): phi's
        saliency point for RiEMann) for one raw scene given as numpy arrays.

        With ``turns`` > 1 the scene is also turned about its centre ``turns - 1`` times
        (fixed turns), each turn predicted in one batch and turned back, and the largest
        agreeing set averaged (:mod:`riemann.policy.turns`): steadier, and slower by
        about that factor.
        """
        check_cloud(xyz, rgb, "predict", min_points=self.config.min_roi_points)
        xyz = np.asarray(xyz, dtype=np.float64)
        rgb = np.asarray(rgb, dtype=np.float64)
        config = self.config.preprocess
        if turns > 1 and config.crop_side is not None:  # the crop is a world-frame box
            xyz, rgb = crop_to_cube(xyz, rgb, config.crop_center, config.crop_side)
            config = replace(config, crop_side=None)
        rotations = scene_turns(turns)
        centre = xyz.mean(0)
        clouds = [preprocess_cloud(turn(xyz, R, centre), rgb, config) for R in rotations]
        param = next(self.parameters())
        to = dict(dtype=param.dtype, device=param.device)
        out = self(
            [torch.as_tensor(c[0], **to) for c in clouds],
            [torch.as_tensor(c[1], **to) for c in clouds],
        )
        return average_turns(
            rotations,
            centre,
            pose=_numpy(out.pose),
            saliency_point=_numpy(out.saliency_point),
            direction=None if out.direction is None else _numpy(out.direction),
        )


def _numpy(t: torch.Tensor) -> np.ndarray:
    return t.cpu().double().numpy()
