"""The RiEMann policy (paper section 4.2) as three named steps.

1. :meth:`~RiEMannPolicy.locate`: ``phi`` scores every point (type-0); its softmax-weighted
   mean (with ``saliency_peak``, at inference: over the points near the top-scoring one)
   is the saliency point, and the points within ``r1`` of it are the region of interest
   B_ROI.
2. :meth:`~RiEMannPolicy.translate`: on B_ROI, ``psi1`` gives a type-0 affordance whose
   softmax-weighted mean is the translation.
3. :meth:`~RiEMannPolicy.orient`: ``psi2`` gives three type-1 fields (a fourth for the
   articulated direction), mean-pooled within ``r2`` of the translation, normalised and
   orthogonalised by IMGS into a proper rotation.

In training each step is given correct inputs (:class:`TeacherForcing`) instead of the
step before's prediction.

``orientation_roi: translation`` departs from the paper at inference: psi2's ROI is
centred on psi1's translation instead of phi's point, since psi2 learns from ROIs centred
on the target and its fields depend on where the ROI's border is.

``anchor: true`` is for targets off the cloud (a place stage's hand, about 13 cm from
every point): phi and psi1 aim at an anchor a, a cloud point, and the translation is
psi1's point plus the rotated constant ``anchor_offset`` t_o: t = a_hat + R_hat t_o, the
paper's per-task offset stated equivariantly. In training the anchor is a = t + R c, with
``anchor_query`` c a constant of the task in the gripper frame, so that a moves rigidly
with the target; the training module sets c from the demos, the median offset of the
cloud point nearest the target (re-anchored: the point nearest the target itself jumps
between parts of a receiver 13 cm away, 6 cm of spread on the rack), so that a lies on
the cloud's surface, and t_o = -c. The nearest cloud point itself is no target: it
moves with the sampling (up to half the spacing), and that jitter went into every
translation (the mug pick's held-out T error 1.9 cm against 0.6 cm without the anchor).
psi2's ROI and pooling are centred on the anchor.

Every step uses positions only through distances, invariant scores and softmax-weighted
means, so the whole policy is SE(3)-equivariant: move the cloud by ``g`` and the predicted
pose moves by ``g``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from riemann.data.batch import PointBatch, as_point_batch
from riemann.geometry import imgs
from riemann.nn import build_backbone, vector_irreps
from riemann.policy.config import LossConfig, PolicyConfig
from riemann.policy.contract import ScenePolicy
from riemann.policy.loss import policy_loss
from riemann.policy.output import PolicyOutput, TeacherForcing
from riemann.policy.segments import (
    segment_argmax,
    segment_softmax,
    segment_sum,
    weighted_mean,
)

INPUT_IRREPS = "4x0e"  # RGB and a constant 1, so that black points still carry geometry


def input_features(points: PointBatch, dtype: torch.dtype) -> torch.Tensor:
    """The networks' scalar inputs (``INPUT_IRREPS``): RGB and a constant 1 -> (M, 4)."""
    ones = torch.ones_like(points.rgb[:, :1])
    return torch.cat([points.rgb, ones], -1).to(dtype)


def region_of_interest(
    points: PointBatch, centre: torch.Tensor, radius: float, min_points: int
) -> PointBatch:
    """Points within ``radius`` of each cloud's ``centre`` (B, 3).

    A cloud with fewer than ``min_points`` points inside keeps its ``min_points`` nearest
    ones instead, so the region is never empty (distances only: equivariant).
    """
    d = (points.xyz - centre[points.batch]).norm(dim=-1)
    order = torch.argsort(d)
    order = order[torch.argsort(points.batch[order], stable=True)]
    sorted_batch = points.batch[order]
    first = torch.searchsorted(sorted_batch, sorted_batch)
    rank = torch.empty_like(order)
    rank[order] = torch.arange(order.numel(), device=order.device) - first
    keep = (d < radius) | (rank < min_points)
    return PointBatch(points.xyz[keep], points.rgb[keep], points.batch[keep], points.num_clouds)


def _pool_weights(
    roi: PointBatch, centre: torch.Tensor, radius: float, fallback: torch.Tensor | None
) -> torch.Tensor:
    """Weights (M,) of the mean over the ROI points within ``radius`` of each cloud's
    ``centre`` (B, 3). A cloud with no such point uses the ``fallback`` weights (psi1's,
    on psi1's ROI), or, without them, its uniform mean."""
    B = roi.num_clouds
    near = ((roi.xyz - centre[roi.batch]).norm(dim=-1) < radius).to(roi.xyz.dtype)
    count = segment_sum(near, roi.batch, B)[roi.batch]
    if fallback is None:
        fallback = 1 / segment_sum(torch.ones_like(near), roi.batch, B)[roi.batch]
    return torch.where(count > 0, near / count.clamp_min(1), fallback)


def near_peak(logits: torch.Tensor, points: PointBatch, radius: float) -> torch.Tensor:
    """``logits`` (M,) with the points farther than ``radius`` from their cloud's
    top-scoring point masked out (-inf): a softmax of them reads the heat map's strongest
    mode alone, equivariantly (the top point moves with the cloud)."""
    top = points.xyz[segment_argmax(logits, points.batch, points.num_clouds)]
    far = (points.xyz - top[points.batch]).norm(dim=-1) >= radius
    return logits.masked_fill(far, -torch.inf)


def mode_points(
    logits: torch.Tensor, xyz: torch.Tensor, count: int, separation: float, radius: float
) -> torch.Tensor:
    """Up to ``count`` modes of one cloud's heat map ``logits`` (N,), (K, 3): greedily the
    top-scoring point at least ``separation`` from the modes before, each read as the
    softmax mean of the points within ``radius`` of it; the first is the strongest."""
    if count < 1:
        raise ValueError(f"modes must be at least 1, got {count}")
    free = torch.ones_like(logits, dtype=torch.bool)
    modes = []
    while len(modes) < count and bool(free.any()):
        top = int(logits.masked_fill(~free, -torch.inf).argmax())
        distance = (xyz - xyz[top]).norm(dim=-1)
        weights = torch.softmax(logits.masked_fill(distance >= radius, -torch.inf), 0)
        modes.append(weights @ xyz)
        free &= distance >= separation
    return torch.stack(modes)


def nearest_points(xyz: list[torch.Tensor], target: torch.Tensor) -> torch.Tensor:
    """The point of each cloud ``xyz[b]`` (N_b, 3) nearest ``target[b]`` -> (B, 3): the
    anchor of ``anchor: true``, which moves with the cloud."""
    return torch.stack([x[(x - t).norm(dim=-1).argmin()] for x, t in zip(xyz, target, strict=True)])


def _unit(v: torch.Tensor, eps: float = 1e-9) -> torch.Tensor:
    return v / v.norm(dim=-1, keepdim=True).clamp_min(eps)


ANCHOR_STEPS = 2  # re-anchorings of the query point: the spread settles after one
# A target nearer the demos' raw clouds than this (median) lies on the object, between a
# grasp's pads (the mug's pick: 4 mm), and is aimed at directly (c = 0): through an anchor
# 1.4 cm off, the mug pick's held-out T D_geo was 0.22-0.65 against 0.16. The others lie
# off the cloud (the faucet's push pose 1.3 cm beside the lever, the plane's TCP 2.1 cm
# inside the fuselage, a place 13 cm from everything) and need the anchor.
ON_CLOUD = 0.008


class RiEMannPolicy(ScenePolicy):
    """SE(3)-equivariant policy: a coloured scene cloud -> target end-effector pose.

    It answers the contract of :mod:`riemann.policy.contract`, as the baseline
    :class:`~riemann.policy.baseline.PointNetPolicy` does.
    """

    name = "riemann"  # the ``policy`` key of a model YAML and of a checkpoint
    config_class = PolicyConfig
    teacher_forcing = True  # its steps can be given true inputs (diagnostics)

    def __init__(self, config: PolicyConfig):
        super().__init__()
        self.config = config
        kind = config.backbone
        self.saliency = build_backbone(kind, INPUT_IRREPS, "1x0e", config.saliency)
        self.translation_net = build_backbone(kind, INPUT_IRREPS, "1x0e", config.translation)
        self.num_vectors = 4 if config.direction else 3
        self.orientation = build_backbone(
            kind, INPUT_IRREPS, vector_irreps(self.num_vectors), config.orientation
        )
        if config.anchor:  # t_o and c in the gripper frame; buffers, so checkpoints carry them
            self.register_buffer("anchor_offset", torch.zeros(3))
            self.register_buffer("anchor_query", torch.zeros(3))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_yaml(cls, path: str | Path, overrides: dict[str, Any] | None = None) -> RiEMannPolicy:
        """Build an untrained policy from a model YAML (see :mod:`riemann.policy.config`)."""
        return cls(PolicyConfig.from_yaml(path, overrides))

    @classmethod
    def load(cls, checkpoint_path: str | Path, map_location: str = "cpu") -> RiEMannPolicy:
        """A trained policy from a training checkpoint (it carries its own configuration)."""
        ckpt = torch.load(checkpoint_path, map_location=map_location, weights_only=True)
        return cls.from_checkpoint(ckpt, str(checkpoint_path))

    def upgrade_weights(self, weights: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        if self.config.anchor:  # written before the query point: the anchor nearest the target
            weights.setdefault("anchor_query", torch.zeros(3))
        return weights

    def registration_region(self) -> tuple[np.ndarray, float]:
        """With ``anchor: true`` the region is centred on the anchor (c in the gripper
        frame), since the target itself lies off the cloud."""
        centre, radius = super().registration_region()
        if self.config.anchor:
            centre = self.anchor_query.double().cpu().numpy()
        return centre, radius

    def reference_point(self, target: torch.Tensor) -> torch.Tensor:
        """(B, 3) the true point phi and psi1 aim at for target poses ``target`` (B, 4, 4):
        the target's translation t, or with ``anchor: true`` the anchor t + R c
        (c: ``anchor_query``)."""
        t = target[:, :3, 3]
        if not self.config.anchor:
            return t
        return t + target[:, :3, :3] @ self.anchor_query.to(t.dtype)

    # ------------------------------------------------------------------ training
    def training_loss(
        self,
        batch: dict[str, Any],
        loss: LossConfig,
        position_only: bool = False,
        roi_jitter: float = 0.0,
        pool_jitter: float = 0.0,
    ) -> dict[str, torch.Tensor]:
        """Loss terms of one training batch under teacher forcing, as in the authors'
        code: both ROIs and psi2's pooling centred on the true point (the target, or the
        anchor), psi1's ROI moved by Gaussian noise of ``roi_jitter`` metres per axis so
        that psi1 learns to find the target from ROIs as far off as phi's; psi2 pools at
        psi1's prediction, so that it learns correct axes wherever psi1 points, or with
        ``pool_jitter`` at the true point moved by noise of that many metres per axis."""
        reference = self.reference_point(batch["pose"])
        teacher = TeacherForcing.on(reference, roi_jitter, pool_jitter=pool_jitter)
        out = self(batch["xyz"], batch["rgb"], teacher=teacher)
        return policy_loss(
            out,
            batch["pose"],
            batch.get("direction"),
            loss,
            position_only=position_only,
            anchor_target=reference if self.config.anchor else None,
        )

    @torch.no_grad()
    def calibrate(self, xyz: list[torch.Tensor], pose: torch.Tensor) -> None:
        """Constants of the task from the training demos (clouds ``xyz``, target poses
        ``pose`` (B, 4, 4)) before the first step. With ``anchor: true``: the query point
        c, the median over the demos of R^T (a - t) for a the cloud point nearest
        t + R c, re-anchored ``ANCHOR_STEPS`` times from the point nearest the target
        itself, and the offset t_o = -c; c = 0 (the target itself) where the targets lie
        on the cloud (:data:`ON_CLOUD`). Without the anchor there is nothing to set."""
        if not self.config.anchor:
            return
        R_T, t = pose[:, :3, :3].transpose(-1, -2), pose[:, :3, 3]
        xyz = [x.to(t.dtype) for x in xyz]

        def in_gripper(v: torch.Tensor) -> torch.Tensor:
            return (R_T @ v[..., None])[..., 0]

        self.anchor_query.zero_()
        self.anchor_offset.zero_()
        if (nearest_points(xyz, t) - t).norm(dim=-1).median() < ON_CLOUD:
            return
        for _ in range(ANCHOR_STEPS):
            a = nearest_points(xyz, self.reference_point(pose))
            self.anchor_query.copy_(in_gripper(a - t).median(0).values)
        self.anchor_offset.copy_(-self.anchor_query)

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """The networks' parameters by the learning rate they take (``lr_<name>``)."""
        return {
            "saliency": list(self.saliency.parameters()),
            "translation": list(self.translation_net.parameters()),
            "orientation": list(self.orientation.parameters()),
        }

    # ------------------------------------------------------------------ inference
    def forward(
        self,
        xyz: torch.Tensor | list[torch.Tensor],
        rgb: torch.Tensor | list[torch.Tensor],
        mask: torch.Tensor | None = None,
        teacher: TeacherForcing | None = None,
    ) -> PolicyOutput:
        """Run the three steps on the points exactly as given.

        ``xyz``, ``rgb``: (B, N, 3) tensors (with an optional (B, N) bool ``mask`` for
        padding) or lists of (N_i, 3). ``teacher`` replaces predicted centres by given
        ones (training, diagnostics); None predicts every one, as at inference.
        """
        teacher = teacher or TeacherForcing()
        points = as_point_batch(xyz, rgb, mask, min_points=self.config.min_roi_points)
        saliency_logits, saliency_point = self.locate(points)
        return self.read_from(points, saliency_logits, saliency_point, teacher)

    @torch.no_grad()
    def read_modes(self, xyz: torch.Tensor, rgb: torch.Tensor, modes: int) -> PolicyOutput:
        """One cloud (N, 3) read from each of phi's ``modes`` strongest modes: B = K <=
        ``modes`` readings, psi1 and psi2 run on each mode's ROI in one batch, phi once.

        The modes are phi's top-scoring points at least r2 + ``saliency_peak`` apart
        (greedy), each read as the softmax mean near it (:func:`mode_points`), the first
        as :meth:`locate` reads it: hypotheses for registration to verify where the
        strongest mode is on the wrong object or part. Distances and scores only:
        equivariant like the reading itself."""
        points = as_point_batch([xyz], [rgb], min_points=self.config.min_roi_points)
        logits, first = self.locate(points)
        radius = self.config.saliency_peak or self.config.r2
        centres = mode_points(logits, points.xyz, modes, self.config.r2 + radius, radius)
        centres[0] = first[0]
        k, n = len(centres), len(points.xyz)
        copies = PointBatch(
            points.xyz.repeat(k, 1),
            points.rgb.repeat(k, 1),
            torch.arange(k, device=xyz.device).repeat_interleave(n),
            k,
        )
        return self.read_from(copies, logits.repeat(k), centres, TeacherForcing())

    def read_from(
        self,
        points: PointBatch,
        saliency_logits: torch.Tensor,
        saliency_point: torch.Tensor,
        teacher: TeacherForcing,
    ) -> PolicyOutput:
        """psi1 and psi2 from phi's reading (its logits (M,), its point (B, 3))."""
        dtype = points.xyz.dtype
        roi_center = teacher.roi_center
        centre = saliency_point.detach() if roi_center is None else roi_center.to(dtype)
        roi, translation_logits, w_t, point = self.translate(points, centre)
        orientation = self.orient(points, roi, w_t, point, teacher)
        translation = point
        if self.config.anchor:  # psi1's point is the anchor; t = a + R t_o
            translation = point + orientation["rotation"] @ self.anchor_offset.to(dtype)
        return PolicyOutput(
            translation=translation,
            saliency_point=saliency_point,
            saliency_logits=saliency_logits,
            translation_logits=translation_logits,
            points=points,
            roi=roi,
            anchor=point if self.config.anchor else None,
            **orientation,
        )

    def locate(self, points: PointBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """phi: per-point logits (M,) and the saliency point (B, 3), their softmax mean;
        at inference with ``saliency_peak``, the mean near the top-scoring point. Training
        keeps the whole cloud's mean: its squared error is the gradient that reaches every
        point, the peak's would reach only the points around a peak that may be wrong."""
        logits = self.saliency(points.xyz, input_features(points, points.xyz.dtype), points.batch)
        logits = logits[:, 0]
        read = logits
        if self.config.saliency_peak is not None and not self.training:
            read = near_peak(logits, points, self.config.saliency_peak)
        weights = segment_softmax(read, points.batch, points.num_clouds)
        return logits, weighted_mean(weights, points.xyz, points.batch, points.num_clouds)

    def translate(
        self, points: PointBatch, centre: torch.Tensor
    ) -> tuple[PointBatch, torch.Tensor, torch.Tensor, torch.Tensor]:
        """psi1 on the ROI within r1 of ``centre`` (B, 3): the ROI, its logits, their
        softmax weights and the weighted mean point (B, 3): the translation, or with
        ``anchor: true`` the anchor."""
        roi = region_of_interest(points, centre, self.config.r1, self.config.min_roi_points)
        logits = self.translation_net(roi.xyz, input_features(roi, roi.xyz.dtype), roi.batch)
        logits = logits[:, 0]
        weights = segment_softmax(logits, roi.batch, roi.num_clouds)
        return roi, logits, weights, weighted_mean(weights, roi.xyz, roi.batch, roi.num_clouds)

    def orient(
        self,
        points: PointBatch,
        roi: PointBatch,
        translation_weights: torch.Tensor,
        point: torch.Tensor,
        teacher: TeacherForcing,
    ) -> dict[str, Any]:
        """psi2: the rotation (B, 3, 3) and direction from its vector fields pooled within
        r2 of psi1's ``point``, on psi1's ``roi`` or, when cascaded (``orientation_roi:
        translation`` or a given centre), on the ROI around that centre. Returns the
        :class:`PolicyOutput` fields it decides."""
        dtype = points.xyz.dtype
        centre = teacher.orientation_center
        if centre is None and self.config.orientation_roi == "translation":
            centre = point.detach()
        o_roi, fallback = roi, translation_weights
        if centre is not None:
            o_roi = region_of_interest(
                points, centre.to(dtype), self.config.r1, self.config.min_roi_points
            )
            fallback = None
        vectors = self.orientation(o_roi.xyz, input_features(o_roi, dtype), o_roi.batch)
        vectors = vectors.reshape(-1, self.num_vectors, 3)
        pool = point if teacher.pool_center is None else teacher.pool_center.to(dtype)
        w_pool = _pool_weights(o_roi, pool, self.config.r2, fallback)
        pooled = weighted_mean(w_pool, vectors, o_roi.batch, o_roi.num_clouds)  # (B, V, 3)
        axes = _unit(pooled[:, :3]).transpose(-1, -2)  # columns are the axes
        return {
            "rotation": imgs(axes),
            "axes": axes,
            "direction": _unit(pooled[:, 3]) if self.config.direction else None,
            "orientation_roi": o_roi,
            "vectors": vectors,
            "pool_weights": w_pool,
        }
