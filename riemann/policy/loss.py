"""Algorithm 1's loss and the dense terms added to it, weighted by a
:class:`~riemann.policy.config.LossConfig`.

Every term depends on positions only through distances or on vectors through the
pose's own frame, so the loss is invariant and training keeps the policy equivariant.
"""

from __future__ import annotations

import torch
from torch.nn import functional as F

from riemann.data.batch import PointBatch
from riemann.policy.config import LossConfig
from riemann.policy.output import PolicyOutput
from riemann.policy.segments import segment_log_softmax, segment_sum


def gaussian_heatmap_divergence(
    points: PointBatch, logits: torch.Tensor, target: torch.Tensor, sigma: float
) -> torch.Tensor:
    """Mean over clouds of KL(q || p): p the softmax of ``logits`` over each cloud of
    ``points``, q a Gaussian of width ``sigma`` (metres) around ``target`` (B, 3),
    normalised over the same points."""
    batch, B = points.batch, points.num_clouds
    d2 = (points.xyz - target[batch]).pow(2).sum(-1)
    log_q = segment_log_softmax(-d2 / (2 * sigma**2), batch, B)
    log_p = segment_log_softmax(logits, batch, B)
    return segment_sum(log_q.exp() * (log_q - log_p), batch, B).mean()


def heatmap_divergence(
    out: PolicyOutput, target: torch.Tensor, sigma: float, network: str = "saliency"
) -> torch.Tensor:
    """:func:`gaussian_heatmap_divergence` of phi's map over the cloud (``network``
    ``"saliency"``) or psi1's over its ROI (``"translation"``).

    Every point gets a label (near the target or not) instead of one gradient through
    the weighted mean, which only tells the far points to weigh less all together. For
    psi1, whose ROI holds no far context, it is what lets psi1 find the target from an
    ROI that is off (``roi_jitter``); for phi it sharpens the map but leans on the scene's
    context (``results/learning/README.md``), so it is on only where phi must find a
    small anchor or object in a whole scene (``conf/recipe/grasp.yaml``, ``place.yaml``).
    """
    points, logits = {
        "saliency": (out.points, out.saliency_logits),
        "translation": (out.roi, out.translation_logits),
    }[network]
    return gaussian_heatmap_divergence(points, logits, target, sigma)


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
    config: LossConfig | None = None,
    position_only: bool = False,
    anchor_target: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """The loss terms and their weighted ``total`` (see :class:`LossConfig`; None: its
    defaults).

    ``position_only`` drops the orientation terms (the warm-up). ``anchor_target``
    (B, 3), for a policy with ``anchor: true``: phi's, psi1's and the heat maps' target
    instead of the pose's translation (the offset t_o is not learned).
    """
    config = config or LossConfig()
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
    if config.heatmap_weight > 0:
        terms["heatmap"] = heatmap_divergence(out, t, config.heatmap_sigma)
        total = total + config.heatmap_weight * terms["heatmap"]
    if config.translation_heatmap_weight > 0:
        terms["translation_heatmap"] = heatmap_divergence(
            out, t, config.heatmap_sigma, "translation"
        )
        total = total + config.translation_heatmap_weight * terms["translation_heatmap"]
    if config.axis_field_weight > 0:
        terms["axis_field"] = axis_field_error(out, R)
        orientation = orientation + config.axis_field_weight * terms["axis_field"]
    terms["total"] = total if position_only else total + config.axis_weight * orientation
    return terms
