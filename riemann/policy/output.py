"""What a policy's forward pass returns, and the centres teacher forcing gives it.

Its own module so that the loss (:mod:`riemann.policy.loss`) and the policies
(:mod:`riemann.policy.model`, :mod:`riemann.policy.baseline`) share it without importing
each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from riemann.data.batch import PointBatch
from riemann.geometry import make_pose


@dataclass
class PolicyOutput:
    """Predictions for a batch of B clouds (and what the loss needs)."""

    translation: torch.Tensor  # (B, 3)
    rotation: torch.Tensor  # (B, 3, 3), proper rotations
    direction: torch.Tensor | None  # (B, 3) unit vectors, or None
    saliency_point: torch.Tensor  # (B, 3)
    axes: torch.Tensor  # (B, 3, 3) normalised pooled axes as columns, before IMGS
    saliency_logits: torch.Tensor  # (M,) one per input point
    translation_logits: torch.Tensor  # psi1's, one per point of ``roi``
    points: PointBatch  # the cloud phi saw
    roi: PointBatch  # the region of interest psi1 saw
    orientation_roi: PointBatch  # the one psi2 saw: ``roi`` unless the ROIs are cascaded
    vectors: torch.Tensor  # psi2's per-point vector fields, (points of orientation_roi, V, 3)
    pool_weights: torch.Tensor  # their pooling weights (points of orientation_roi,)
    anchor: torch.Tensor | None = None  # (B, 3) psi1's point with ``anchor: true``, else None

    @property
    def pose(self) -> torch.Tensor:
        """(B, 4, 4) predicted end-effector poses."""
        return make_pose(self.rotation, self.translation)


@dataclass(frozen=True)
class TeacherForcing:
    """Centres given to the steps instead of the step before's prediction.

    In training every network learns from correct inputs (the authors' code centres both
    ROIs on the target); evaluation uses the same object to measure what each step costs
    the next. ``None`` fields use the predictions, as at inference.
    """

    roi_center: torch.Tensor | None = None  # (B, 3) psi1's ROI, instead of phi's point
    orientation_center: torch.Tensor | None = None  # (B, 3) psi2's ROI
    pool_center: torch.Tensor | None = None  # (B, 3) the r2 pooling, instead of psi1's point

    @classmethod
    def on(
        cls,
        point: torch.Tensor,
        roi_jitter: float = 0.0,
        pool: bool = False,
        pool_jitter: float = 0.0,
    ) -> TeacherForcing:
        """Both ROIs centred on ``point`` (B, 3), psi1's moved by Gaussian noise of
        ``roi_jitter`` metres per axis (so that psi1 learns to find the target from ROIs
        as far off as phi's); the pooling too when ``pool``. With ``pool_jitter``, psi2's
        ROI and pooling move together by noise of that many metres per axis, as they
        follow psi1's point at inference, so that psi2 learns the target's axes from
        points as far off as psi1's."""
        orientation = point
        if pool_jitter:
            orientation = point + pool_jitter * torch.randn_like(point)
        return cls(
            roi_center=point + roi_jitter * torch.randn_like(point),
            orientation_center=orientation,
            pool_center=orientation if pool or pool_jitter else None,
        )
