"""The training loss: Algorithm 1's terms against hand-computed values, the heat maps and
psi2's per-point axis term."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from riemann.data.batch import PointBatch
from riemann.geometry import random_rotation
from riemann.policy import LossConfig, PolicyOutput, policy_loss
from riemann.policy.loss import axis_field_error, heatmap_divergence
from riemann.policy.segments import segment_softmax


def _output(xyz: torch.Tensor, logits: torch.Tensor, batch: torch.Tensor) -> PolicyOutput:
    """An output whose saliency point is the softmax mean of ``logits``; other fields fixed."""
    B = int(batch.max()) + 1
    points = PointBatch(xyz, torch.zeros_like(xyz), batch, B)
    w = segment_softmax(logits, batch, B)
    saliency = torch.zeros(B, 3, dtype=xyz.dtype).index_add_(0, batch, w[:, None] * xyz)
    eye = torch.eye(3, dtype=xyz.dtype).expand(B, 3, 3)
    return PolicyOutput(
        translation=saliency,
        rotation=eye,
        direction=None,
        saliency_point=saliency,
        axes=eye,
        saliency_logits=logits,
        translation_logits=logits,
        points=points,
        roi=points,
        orientation_roi=points,
        vectors=torch.eye(3, dtype=xyz.dtype).expand(len(xyz), 3, 3),
        pool_weights=w,
    )


def _target(t: torch.Tensor) -> torch.Tensor:
    pose = torch.eye(4, dtype=t.dtype).repeat(len(t), 1, 1)
    pose[:, :3, 3] = t
    return pose


def test_algorithm_1_terms_by_hand():
    xyz = torch.tensor([[0.0, 0, 0], [0.2, 0, 0]], dtype=torch.float64)
    out = _output(xyz, torch.zeros(2, dtype=torch.float64), torch.zeros(2, dtype=torch.long))
    target = _target(torch.tensor([[0.1, 0.3, 0.0]], dtype=torch.float64))
    target[0, :3, :3] = torch.tensor([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=torch.float64)
    terms = policy_loss(out, target, config=LossConfig(axis_weight=0.1))
    # The saliency point is the midpoint (0.1, 0, 0): squared error 0.09 over 3 coordinates.
    assert math.isclose(terms["saliency"].item(), 0.03)
    assert math.isclose(terms["translation"].item(), 0.03)
    # Identity against a quarter turn about z: four entries off by 1 out of nine.
    assert math.isclose(terms["axes"].item(), 4 / 9)
    assert math.isclose(terms["total"].item(), 0.06 + 0.1 * 4 / 9)
    assert "heatmap" not in terms
    assert math.isclose(policy_loss(out, target, position_only=True)["total"].item(), 0.06)


def test_heatmap_divergence_by_hand_and_zero_at_its_label():
    sigma = 0.1
    xyz = torch.tensor([[0.0, 0, 0], [0.1, 0, 0], [0.0, 0.2, 0]], dtype=torch.float64)
    batch = torch.zeros(3, dtype=torch.long)
    target = torch.zeros(1, 3, dtype=torch.float64)
    # Squared distances 0, 0.01, 0.04 -> label proportional to exp(0), exp(-0.5), exp(-2).
    q = torch.tensor([1.0, math.exp(-0.5), math.exp(-2.0)], dtype=torch.float64)
    q = q / q.sum()
    uniform = heatmap_divergence(
        _output(xyz, torch.zeros(3, dtype=torch.float64), batch), target, sigma
    )
    assert math.isclose(uniform.item(), float((q * (q * 3).log()).sum()), rel_tol=1e-12)
    at_label = heatmap_divergence(_output(xyz, q.log() + 7.0, batch), target, sigma)
    assert abs(at_label.item()) < 1e-12
    out = _output(xyz, torch.zeros(3, dtype=torch.float64), batch)
    terms = policy_loss(
        out, _target(target), config=LossConfig(heatmap_weight=0.5, heatmap_sigma=sigma)
    )
    assert math.isclose(
        terms["total"].item(),
        (terms["saliency"] + terms["translation"] + 0.1 * terms["axes"] + 0.5 * uniform).item(),
        rel_tol=1e-12,
    )


def test_heatmap_divergence_is_per_cloud_and_invariant_to_rigid_motions():
    torch.manual_seed(0)
    xyz = torch.rand(50, 3, dtype=torch.float64)
    logits = torch.randn(50, dtype=torch.float64)
    batch = torch.cat([torch.zeros(20), torch.ones(30)]).long()
    target = torch.rand(2, 3, dtype=torch.float64)
    both = heatmap_divergence(_output(xyz, logits, batch), target, 0.05)
    alone = [
        heatmap_divergence(
            _output(
                xyz[batch == b],
                logits[batch == b],
                torch.zeros(int((batch == b).sum()), dtype=torch.long),
            ),
            target[b : b + 1],
            0.05,
        )
        for b in (0, 1)
    ]
    torch.testing.assert_close(both, (alone[0] + alone[1]) / 2)
    R, t = random_rotation(dtype=torch.float64), torch.rand(3, dtype=torch.float64)
    moved = heatmap_divergence(_output(xyz @ R.T + t, logits, batch), target @ R.T + t, 0.05)
    torch.testing.assert_close(moved, both, rtol=1e-12, atol=1e-12)


def test_psi1s_heatmap_reads_its_roi_and_logits():
    torch.manual_seed(1)
    xyz, roi_xyz = torch.rand(40, 3, dtype=torch.float64), torch.rand(12, 3, dtype=torch.float64)
    logits, roi_logits = torch.randn(40, dtype=torch.float64), torch.randn(12, dtype=torch.float64)
    target = torch.rand(1, 3, dtype=torch.float64)
    out = _output(xyz, logits, torch.zeros(40, dtype=torch.long))
    roi = _output(roi_xyz, roi_logits, torch.zeros(12, dtype=torch.long))
    out.roi, out.translation_logits = roi.points, roi_logits
    psi1 = heatmap_divergence(out, target, 0.05, network="translation")
    torch.testing.assert_close(psi1, heatmap_divergence(roi, target, 0.05), rtol=1e-12, atol=0)
    assert not torch.isclose(psi1, heatmap_divergence(out, target, 0.05))
    terms = policy_loss(
        out,
        _target(target),
        config=LossConfig(heatmap_sigma=0.05, translation_heatmap_weight=0.5),
    )
    assert "heatmap" not in terms
    torch.testing.assert_close(terms["translation_heatmap"], psi1)
    torch.testing.assert_close(
        terms["total"], terms["saliency"] + terms["translation"] + 0.1 * terms["axes"] + 0.5 * psi1
    )


def test_axis_field_error_by_hand():
    xyz = torch.zeros(3, 3, dtype=torch.float64)
    out = _output(xyz, torch.zeros(3, dtype=torch.float64), torch.zeros(3, dtype=torch.long))
    quarter = torch.tensor([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=torch.float64)
    out.vectors = torch.stack([torch.eye(3), quarter.T, 2 * torch.eye(3)]).double()
    out.pool_weights = torch.tensor([0.5, 0.5, 0.0], dtype=torch.float64)  # the third not pooled
    # Rows of the second point's vectors are the target's axes: no error. The first, the
    # identity, is off by 1 in four of nine entries.
    assert math.isclose(axis_field_error(out, quarter[None]).item(), 0.5 * 4 / 9)
    target = _target(torch.zeros(1, 3, dtype=torch.float64))
    target[0, :3, :3] = quarter
    terms = policy_loss(out, target, config=LossConfig(axis_weight=0.1, axis_field_weight=2.0))
    assert math.isclose(terms["axis_field"].item(), 0.5 * 4 / 9)
    assert math.isclose(
        terms["total"].item(),
        (
            terms["saliency"]
            + terms["translation"]
            + 0.1 * (terms["axes"] + 2.0 * terms["axis_field"])
        ).item(),
    )


def test_anchor_target_labels_phi_and_psi1():
    xyz = torch.tensor([[0.0, 0, 0], [0.1, 0, 0], [0, 0.2, 0]], dtype=torch.float64)
    logits = torch.tensor([0.3, -0.1, 0.5], dtype=torch.float64)
    out = _output(xyz, logits, torch.zeros(3, dtype=torch.long))
    psi1 = torch.tensor([[0.05, 0.0, 0.0]], dtype=torch.float64)
    out = dataclasses.replace(out, anchor=psi1, translation=psi1 + 1.0)  # t = anchor + R t_o
    anchor, target = xyz[1:2], _target(torch.tensor([[0.1, 0.0, 0.13]], dtype=torch.float64))
    terms = policy_loss(out, target, anchor_target=anchor)
    saliency = ((out.saliency_point - anchor) ** 2).mean()
    assert math.isclose(terms["saliency"].item(), saliency.item())
    assert math.isclose(terms["translation"].item(), ((psi1 - anchor) ** 2).mean().item())
    with pytest.raises(ValueError, match="anchor_target"):
        policy_loss(out, target)
