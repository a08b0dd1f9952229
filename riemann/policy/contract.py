"""What every policy is, whatever its networks: the contract the simulator, the server,
the evaluation and the training module rely on.

A policy is a :class:`torch.nn.Module` with a ``config`` (whose ``preprocess`` section
says how a raw scene is cropped, voxelised and sampled), a ``forward`` on clouds that
returns translation, rotation, pose, direction and its heat map's point, and:

- ``predict(xyz, rgb, turns, refine, tcp_pose, hand_mask, in_hand)`` on one raw numpy
  scene (here, shared), refined by the checkpoint's registration template when it has one,
  and given the hand, corrected for how it holds the object
  (:mod:`riemann.policy.registration`); options left out take the checkpoint's
  :class:`~riemann.policy.settings.PredictionSettings`, those its table row was made with;
- ``training_loss``, ``calibrate`` and ``parameter_groups`` for
  :class:`riemann.training.module.RiEMannModule` (declared here, given by each policy);
- ``from_checkpoint(ckpt, source)`` and class attributes ``name`` (the ``policy`` key of
  model YAMLs and checkpoints), ``config_class`` and ``teacher_forcing`` (whether its steps
  can be given true inputs, for diagnostics).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import torch
from torch import nn

from riemann.data.batch import check_cloud
from riemann.data.demo import Demo, mask_error
from riemann.data.pointcloud import crop_to_workspace, preprocess_cloud
from riemann.geometry import rigid_transform_error
from riemann.policy.config import LossConfig
from riemann.policy.registration import (
    CHECKPOINT_KEY,
    HELD_KEY,
    RegistrationTemplate,
    held_template,
)
from riemann.policy.registration import in_hand as correct_for_hold
from riemann.policy.settings import CHECKPOINT_KEY as SETTINGS_KEY
from riemann.policy.settings import PredictionSettings
from riemann.policy.turns import average_turns, scene_turns, turn


class ScenePolicy(nn.Module):
    """The shared half of the contract: pre-processing and prediction on a raw scene."""

    name: str
    config_class: type
    teacher_forcing: bool = False
    template: RegistrationTemplate | None = None  # set by training or the checkpoint
    held_template: RegistrationTemplate | None = None  # a stage that starts holding its object
    settings: PredictionSettings = PredictionSettings()  # how predict runs by default
    REGISTRATION_RADIUS = 0.16  # metres around the target, for a policy without r1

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
        for attribute, key in (("template", CHECKPOINT_KEY), ("held_template", HELD_KEY)):
            if key in ckpt:
                setattr(policy, attribute, RegistrationTemplate.from_state(ckpt[key], source, key))
        if SETTINGS_KEY in ckpt:
            policy.settings = PredictionSettings.from_state(ckpt[SETTINGS_KEY], source)
        return policy.eval()

    def registration_region(self) -> tuple[np.ndarray, float]:
        """Centre (in the target frame) and radius of the region the registration
        template covers: the target's origin and ``r1`` when the config has one."""
        return np.zeros(3), float(getattr(self.config, "r1", self.REGISTRATION_RADIUS))

    def build_templates(self, demos: Sequence[Demo]) -> None:
        """The registration template of the training demos and, for a stage that starts
        with the object in the hand, the held object's (:mod:`riemann.policy.registration`)."""
        centre, radius = self.registration_region()
        self.template = RegistrationTemplate.from_demos(
            [d.xyz for d in demos], [d.pose for d in demos], radius, centre
        )
        self.held_template = held_template(demos, radius)

    def template_state(self) -> dict[str, dict[str, torch.Tensor]]:
        """The checkpoint entries of the templates the policy has."""
        entries = {CHECKPOINT_KEY: self.template, HELD_KEY: self.held_template}
        return {key: t.state() for key, t in entries.items() if t is not None}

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

    def read_modes(self, xyz: torch.Tensor, rgb: torch.Tensor, modes: int) -> Any:
        """One cloud read from the ``modes`` strongest modes of a heat map (a batch of
        readings, the strongest first); a policy without a heat map has none."""
        raise ValueError(f"predict: the {self.name} policy has no heat map to read modes of")

    def preprocess(self, xyz: np.ndarray, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Crop, voxel grid and point budget of the configuration, on one raw scene."""
        return preprocess_cloud(
            np.asarray(xyz, dtype=np.float64),
            np.asarray(rgb, dtype=np.float64),
            self.config.preprocess,
        )

    @torch.no_grad()
    def predict(
        self,
        xyz: np.ndarray,
        rgb: np.ndarray,
        turns: int | None = None,
        refine: bool | None = None,
        tcp_pose: np.ndarray | None = None,
        hand_mask: np.ndarray | None = None,
        in_hand: bool | None = None,
        modes: int | None = None,
    ) -> dict[str, Any]:
        """Pose (4x4), direction ((3,) or None) and the heat map's point ((3,): phi's
        saliency point for RiEMann) for one raw scene given as numpy arrays. ``turns``,
        ``refine``, ``in_hand`` and ``modes`` left out (None) are the policy's
        :attr:`settings`.

        With ``turns`` > 1 the scene is also turned about its centre ``turns - 1`` times
        (fixed turns), each turn predicted in one batch and turned back, and the largest
        agreeing set averaged (:mod:`riemann.policy.turns`): steadier, and slower by
        about that factor. With ``refine`` and a registration template, the pose is then
        corrected by registering the scene near it onto the demonstrations', and with
        turns, each turn's pose is, and the reading that fits them best is kept
        (:meth:`~riemann.policy.registration.RegistrationTemplate.refine_turns`); the
        direction and the heat map's point are kept.

        With ``modes`` > 1 (``turns`` 1), the scene is read from each of that many modes of
        the heat map instead (``read_modes``), and with ``refine``, registration verifies
        each reading as it does the turns'; without it the strongest mode's is kept.

        With ``refine`` and ``in_hand``, a held template and the hand's pose ``tcp_pose``
        (a robot knows it), the pose is moved by how the object sits in the hand against the
        demonstrations' hold (:func:`~riemann.policy.registration.in_hand`, registered on
        the scene without ``hand_mask``, (N,) bool, the robot's own points); ``"in_hand"``
        then holds that registration (a :class:`Refinement`), else None.
        """
        check_cloud(xyz, rgb, "predict", min_points=self.config.min_roi_points)
        settings = self.settings.override(turns=turns, refine=refine, in_hand=in_hand, modes=modes)
        turns, refine = settings.turns, settings.refine
        hand = _hand_points(xyz, tcp_pose, hand_mask)
        scene = xyz = np.asarray(xyz, dtype=np.float64)
        rgb = np.asarray(rgb, dtype=np.float64)
        config, least = self.config.preprocess, self.config.min_roi_points
        if turns > 1:  # the crop is a world-frame box
            xyz, rgb = crop_to_workspace(xyz, rgb, config, least)
            config = replace(config, crop_side=None)
        rotations = scene_turns(turns)
        centre = xyz.mean(0)
        clouds = [preprocess_cloud(turn(xyz, R, centre), rgb, config, least) for R in rotations]
        param = next(self.parameters())
        to = dict(dtype=param.dtype, device=param.device)
        xyz_in = [torch.as_tensor(c[0], **to) for c in clouds]
        rgb_in = [torch.as_tensor(c[1], **to) for c in clouds]
        if settings.modes > 1:  # readings of one cloud from phi's modes: hypotheses
            out = self.read_modes(xyz_in[0], rgb_in[0], settings.modes)
            candidates = _numpy(out.pose)
            prediction = {
                "pose": candidates[0],
                "direction": None if out.direction is None else _numpy(out.direction)[0],
                "saliency_point": _numpy(out.saliency_point)[0],
            }
        else:
            out = self(xyz_in, rgb_in)
            prediction = average_turns(
                rotations,
                centre,
                pose=_numpy(out.pose),
                saliency_point=_numpy(out.saliency_point),
                direction=None if out.direction is None else _numpy(out.direction),
            )
            candidates = prediction.pop("turn_poses")
        if refine and self.template is not None:
            # A place registers onto its receiver, the same in every scene, and the hold
            # is in_hand's: the network's depth is kept only where the target object
            # itself is registered, which new instances change (the module's note).
            keep_depth = self.held_template is None
            refined = self.template.refine_turns(scene, candidates, prediction["pose"], keep_depth)
            prediction["pose"] = refined.pose
        prediction["in_hand"] = None
        if refine and settings.in_hand and self.held_template is not None and tcp_pose is not None:
            held = correct_for_hold(prediction["pose"], self.held_template, scene[hand], tcp_pose)
            prediction["pose"], prediction["in_hand"] = held.pose, held
        return prediction


def _hand_points(
    xyz: np.ndarray, tcp_pose: np.ndarray | None, hand_mask: np.ndarray | None
) -> np.ndarray:
    """The scene's points that are not the hand's, as a (N,) bool selection, after
    checking the hand's fields (errors name them)."""
    n = len(xyz)
    if tcp_pose is not None and (why := rigid_transform_error(tcp_pose)) is not None:
        raise ValueError(f"predict: tcp_pose must be a rigid 4x4 transform: {why}")
    if hand_mask is None:
        return np.ones(n, dtype=bool)
    mask = np.asarray(hand_mask)
    if (why := mask_error(mask, n)) is not None:
        raise ValueError(f"predict: hand_mask {why}")
    if tcp_pose is None:
        raise ValueError("predict: hand_mask without tcp_pose; the hand's pose is needed too")
    return ~mask


def _numpy(t: torch.Tensor) -> np.ndarray:
    return t.cpu().double().numpy()
