"""The RiEMann policy (paper section 4.2): saliency -> ROI -> translation + rotation.

``phi`` scores every point (type-0); its softmax-weighted mean is the saliency point and
the points within ``r1`` of it form the region of interest B_ROI. On B_ROI, ``psi1`` gives
a type-0 affordance whose softmax-weighted mean is the translation (plus, optionally, a
type-1 offset field pooled with the same weights), and ``psi2`` gives three type-1 fields
(a fourth for the articulated direction) that are mean-pooled within ``r2`` of the
translation, normalised and orthogonalised by IMGS into a proper rotation.

``orientation_roi: translation`` departs from the paper at inference: psi2's ROI is
centred on psi1's translation instead of phi's point. psi2 learns from ROIs centred on
the target, and its fields depend on where the ROI's border is; on the synthetic test
psi1's translation is 0.5 cm from the target where phi's point is 2-3 cm off
(``results/learning/README.md``).

``anchor: true`` is for targets off the cloud (the place stage's hand, about 13 cm from
every point): phi and psi1 aim at an anchor, the cloud point nearest the target in
training, and the translation is psi1's point plus the rotated constant
``anchor_offset`` t_o, fixed in the gripper frame (the demos' mean of R^T (t - a), set by
the training module): t = a_hat + R_hat t_o, the paper's per-task offset stated
equivariantly. psi2's ROI and pooling are then centred on the anchor, which lies on the
cloud.

Every step uses positions only through distances or softmax-weighted means, so the whole
policy is SE(3)-equivariant: move the cloud by ``g`` and the predicted pose moves by ``g``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from riemann.config import PolicyConfig
from riemann.data.batch import PointBatch, as_point_batch, check_cloud
from riemann.data.pointcloud import preprocess_cloud
from riemann.geometry import imgs, make_pose
from riemann.nn import build_backbone, vector_irreps

INPUT_IRREPS = "4x0e"  # RGB and a constant 1, so that black points still carry geometry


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


def segment_logsumexp(x: torch.Tensor, segment: torch.Tensor, count: int) -> torch.Tensor:
    """log sum exp of ``x`` (M,) within each segment (cloud) given by ``segment`` (M,)."""
    peak = torch.full((count,), -torch.inf, dtype=x.dtype, device=x.device)
    peak = peak.scatter_reduce(0, segment, x.detach(), reduce="amax", include_self=True)
    return peak + segment_sum((x - peak[segment]).exp(), segment, count).log()


def segment_log_softmax(x: torch.Tensor, segment: torch.Tensor, count: int) -> torch.Tensor:
    """Log-softmax of ``x`` (M,) within each segment (cloud) given by ``segment`` (M,)."""
    return x - segment_logsumexp(x, segment, count)[segment]


def segment_softmax(logits: torch.Tensor, segment: torch.Tensor, count: int) -> torch.Tensor:
    """Softmax of ``logits`` (M,) within each segment (cloud) given by ``segment`` (M,)."""
    return segment_log_softmax(logits, segment, count).exp()


def segment_sum(values: torch.Tensor, segment: torch.Tensor, count: int) -> torch.Tensor:
    """Sum of rows of ``values`` (M, ...) per segment -> (count, ...)."""
    out = torch.zeros((count, *values.shape[1:]), dtype=values.dtype, device=values.device)
    return out.index_add_(0, segment, values)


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


def nearest_points(xyz: list[torch.Tensor], target: torch.Tensor) -> torch.Tensor:
    """The point of each cloud ``xyz[b]`` (N_b, 3) nearest ``target[b]`` -> (B, 3): the
    anchor of ``anchor: true``, which moves with the cloud."""
    return torch.stack([x[(x - t).norm(dim=-1).argmin()] for x, t in zip(xyz, target, strict=True)])


def _unit(v: torch.Tensor, eps: float = 1e-9) -> torch.Tensor:
    return v / v.norm(dim=-1, keepdim=True).clamp_min(eps)


class RiEMannPolicy(nn.Module):
    """SE(3)-equivariant policy: a coloured scene cloud -> target end-effector pose."""

    def __init__(self, config: PolicyConfig):
        super().__init__()
        self.config = config
        kind = config.backbone
        self.saliency = build_backbone(kind, INPUT_IRREPS, "1x0e", config.saliency)
        translation_out = "1x0e + 1x1e" if config.offset else "1x0e"
        self.translation_net = build_backbone(
            kind, INPUT_IRREPS, translation_out, config.translation
        )
        self.num_vectors = 4 if config.direction else 3
        self.orientation = build_backbone(
            kind, INPUT_IRREPS, vector_irreps(self.num_vectors), config.orientation
        )
        if config.anchor:  # t_o in the gripper frame; a buffer, so checkpoints carry it
            self.register_buffer("anchor_offset", torch.zeros(3))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_yaml(cls, path: str | Path, overrides: dict[str, Any] | None = None) -> RiEMannPolicy:
        """Build an untrained policy from a model YAML (see :mod:`riemann.config`)."""
        return cls(PolicyConfig.from_yaml(path, overrides))

    @classmethod
    def load(cls, checkpoint_path: str | Path, map_location: str = "cpu") -> RiEMannPolicy:
        """A trained policy from a training checkpoint (it carries its own configuration)."""
        ckpt = torch.load(checkpoint_path, map_location=map_location, weights_only=True)
        return cls.from_checkpoint(ckpt, str(checkpoint_path))

    @classmethod
    def from_checkpoint(cls, ckpt: dict[str, Any], source: str = "checkpoint") -> RiEMannPolicy:
        """A trained policy from a loaded checkpoint dict; errors name ``source``."""
        try:
            config = PolicyConfig.from_dict(ckpt["policy_config"], source=source)
            state = ckpt["state_dict"]
        except (KeyError, TypeError) as e:
            raise ValueError(f"{source}: not a RiEMann training checkpoint ({e})") from e
        policy = cls(config)
        prefix = "policy."
        policy.load_state_dict(
            {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
        )
        return policy.eval()

    def reference_point(self, xyz: list[torch.Tensor], target: torch.Tensor) -> torch.Tensor:
        """(B, 3) the true point phi and psi1 aim at for targets ``target`` (B, 3): the
        target itself, or with ``anchor: true`` each cloud's point nearest it."""
        if not self.config.anchor:
            return target
        return nearest_points(xyz, target.to(xyz[0].dtype)).to(target.dtype)

    # ------------------------------------------------------------------ inference
    def forward(
        self,
        xyz: torch.Tensor | list[torch.Tensor],
        rgb: torch.Tensor | list[torch.Tensor],
        mask: torch.Tensor | None = None,
        roi_center: torch.Tensor | None = None,
        pool_center: torch.Tensor | None = None,
        orientation_center: torch.Tensor | None = None,
    ) -> PolicyOutput:
        """Run on the points exactly as given.

        ``xyz``, ``rgb``: (B, N, 3) tensors (with an optional (B, N) bool ``mask`` for
        padding) or lists of (N_i, 3). ``roi_center`` (B, 3) replaces the saliency point as
        the centre of psi1's ROI, ``orientation_center`` the centre of psi2's (psi1's
        centre or, with ``orientation_roi: translation``, psi1's translation), and
        ``pool_center`` the predicted translation as the centre of the r2 pooling (all
        derived from the ground truth in training, so that each network learns from
        correct inputs); None uses the predictions, as at inference. With ``anchor: true``
        psi1's pooled point (the anchor), not the translation, centres psi2's ROI and pool.
        """
        points = as_point_batch(xyz, rgb, mask, min_points=self.config.min_roi_points)
        dtype = points.xyz.dtype
        B = points.num_clouds

        logits = self.saliency(points.xyz, points.features(dtype), points.batch)[:, 0]
        w_sal = segment_softmax(logits, points.batch, B)
        saliency_point = segment_sum(w_sal[:, None] * points.xyz, points.batch, B)

        r1, min_points = self.config.r1, self.config.min_roi_points
        centre = saliency_point.detach() if roi_center is None else roi_center.to(dtype)
        roi = points.region(centre, r1, min_points)

        t_out = self.translation_net(roi.xyz, roi.features(dtype), roi.batch)
        w_t = segment_softmax(t_out[:, 0], roi.batch, B)
        target_points = roi.xyz + t_out[:, 1:4] if self.config.offset else roi.xyz
        translation = segment_sum(w_t[:, None] * target_points, roi.batch, B)
        anchor = translation if self.config.anchor else None  # psi1's point; t comes below

        if orientation_center is None and self.config.orientation_roi == "translation":
            orientation_center = translation.detach()
        o_roi, w_fallback = roi, w_t
        if orientation_center is not None:
            o_roi = points.region(orientation_center.to(dtype), r1, min_points)
            w_fallback = None
        vectors = self.orientation(o_roi.xyz, o_roi.features(dtype), o_roi.batch)
        vectors = vectors.reshape(-1, self.num_vectors, 3)
        pool = translation if pool_center is None else pool_center.to(dtype)
        w_pool = _pool_weights(o_roi, pool, self.config.r2, w_fallback)
        pooled = segment_sum(w_pool[:, None, None] * vectors, o_roi.batch, B)  # (B, V, 3)

        axes = _unit(pooled[:, :3]).transpose(-1, -2)  # columns are the axes
        rotation = imgs(axes)
        if anchor is not None:
            translation = anchor + rotation @ self.anchor_offset.to(dtype)
        return PolicyOutput(
            translation=translation,
            rotation=rotation,
            direction=_unit(pooled[:, 3]) if self.config.direction else None,
            saliency_point=saliency_point,
            axes=axes,
            saliency_logits=logits,
            translation_logits=t_out[:, 0],
            points=points,
            roi=roi,
            orientation_roi=o_roi,
            vectors=vectors,
            pool_weights=w_pool,
            anchor=anchor,
        )

    def preprocess(self, xyz: np.ndarray, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Crop, voxel grid and point budget of the configuration, on one raw scene."""
        return preprocess_cloud(
            np.asarray(xyz, dtype=np.float64),
            np.asarray(rgb, dtype=np.float64),
            self.config.preprocess,
        )

    @torch.no_grad()
    def predict(self, xyz: np.ndarray, rgb: np.ndarray) -> dict[str, np.ndarray | None]:
        """Pose (4x4) and direction ((3,) or None) for one raw scene given as numpy arrays."""
        check_cloud(xyz, rgb, "predict", min_points=self.config.min_roi_points)
        xyz, rgb = self.preprocess(xyz, rgb)
        param = next(self.parameters())
        to = dict(dtype=param.dtype, device=param.device)
        out = self([torch.as_tensor(xyz, **to)], [torch.as_tensor(rgb, **to)])
        direction = out.direction[0].cpu().double().numpy() if out.direction is not None else None
        return {"pose": out.pose[0].cpu().double().numpy(), "direction": direction}


def heatmap_divergence(
    out: PolicyOutput, target: torch.Tensor, sigma: float, network: str = "saliency"
) -> torch.Tensor:
    """Mean over clouds of KL(q || p): p is phi's softmax over the cloud (``network``
    ``"saliency"``) or psi1's over its ROI (``"translation"``), q a Gaussian of width
    ``sigma`` (metres) around ``target`` (B, 3), normalised over the same points.

    Every point gets a label (near the target or not) instead of one gradient through
    the weighted mean, which only tells the far points to weigh less all together.
    Distances only: the term is invariant, so it keeps the policy equivariant. Measured
    on the synthetic learning test (weight 0.01, sigma 1 cm): phi's held-out error in the
    training distribution halves (2.2 to 1.1 cm), but on 3D rotations it doubles (2.6 to
    5.4 cm): the sharper map leans on the scene's context. So it is off by default.
    For psi1, whose ROI holds no far context, it is what makes psi1 find the target from
    an ROI that is off (``roi_jitter``): 0.4 cm from phi's ROI instead of 1.5-1.8 cm.
    """
    points, logits = {
        "saliency": (out.points, out.saliency_logits),
        "translation": (out.roi, out.translation_logits),
    }[network]
    batch, B = points.batch, points.num_clouds
    d2 = (points.xyz - target[batch]).pow(2).sum(-1)
    log_q = segment_log_softmax(-d2 / (2 * sigma**2), batch, B)
    log_p = segment_log_softmax(logits, batch, B)
    return segment_sum(log_q.exp() * (log_q - log_p), batch, B).mean()


def axis_field_error(out: PolicyOutput, rotation: torch.Tensor) -> torch.Tensor:
    """Mean over clouds of the pooling-weighted mean squared error of psi2's per-point
    axis vectors against the target axes (columns of ``rotation`` (B, 3, 3)).

    The loss of Algorithm 1 supervises only the pooled mean, which any mix of per-point
    vectors can match; this asks every pooled point for the axes, so that the mean does
    not depend on which points the pooling ball happens to hold.
    """
    roi = out.orientation_roi
    target = rotation.transpose(-1, -2)[roi.batch]  # (M, 3, 3): row k is axis k
    error = (out.vectors[:, :3] - target).pow(2).sum((-1, -2)) / 9
    return segment_sum(out.pool_weights * error, roi.batch, roi.num_clouds).mean()


def policy_loss(
    out: PolicyOutput,
    target_pose: torch.Tensor,
    target_direction: torch.Tensor | None = None,
    axis_weight: float = 0.1,
    position_only: bool = False,
    heatmap_weight: float = 0.0,
    heatmap_sigma: float = 0.01,
    translation_heatmap_weight: float = 0.0,
    axis_field_weight: float = 0.0,
    anchor_target: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """Algorithm 1's loss: squared position errors of phi and psi1, squared axis errors.

    ``total = MSE(saliency) + MSE(translation) + axis_weight * (MSE(axes) [+ MSE(dir)])``,
    the weighting of the authors' code; ``position_only`` drops the axis terms (warm-up).
    ``heatmap_weight > 0`` adds that multiple of :func:`heatmap_divergence` for phi,
    ``translation_heatmap_weight > 0`` for psi1 (both of width ``heatmap_sigma``).
    ``axis_field_weight > 0`` adds that multiple of :func:`axis_field_error` to the axes
    term. ``anchor_target`` (B, 3), for a policy with ``anchor: true``: phi's, psi1's and the
    heat maps' target instead of the pose's translation (the offset t_o is not learned).
    """
    t = target_pose[:, :3, 3].to(out.translation.dtype)
    R = target_pose[:, :3, :3].to(out.axes.dtype)
    psi1 = out.translation
    if out.anchor is not None:
        if anchor_target is None:
            raise ValueError("a policy with anchor: true needs the anchor_target")
        t, psi1 = anchor_target.to(t.dtype), out.anchor
    terms = {
        "saliency": F.mse_loss(out.saliency_point, t),
        "translation": F.mse_loss(psi1, t),
        "axes": F.mse_loss(out.axes, R),
    }
    orientation = terms["axes"]
    if out.direction is not None and target_direction is not None:
        terms["direction"] = F.mse_loss(out.direction, target_direction.to(out.direction.dtype))
        orientation = orientation + terms["direction"]
    total = terms["saliency"] + terms["translation"]
    if heatmap_weight > 0:
        terms["heatmap"] = heatmap_divergence(out, t, heatmap_sigma)
        total = total + heatmap_weight * terms["heatmap"]
    if translation_heatmap_weight > 0:
        terms["translation_heatmap"] = heatmap_divergence(out, t, heatmap_sigma, "translation")
        total = total + translation_heatmap_weight * terms["translation_heatmap"]
    if axis_field_weight > 0:
        terms["axis_field"] = axis_field_error(out, R)
        orientation = orientation + axis_field_weight * terms["axis_field"]
    terms["total"] = total if position_only else total + axis_weight * orientation
    return terms
