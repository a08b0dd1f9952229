"""What the policy is fed in training: teacher forcing of the ROIs and the pooling."""

from __future__ import annotations

import torch

from riemann.data.synthetic import synthetic_demo
from riemann.policy import TeacherForcing
from riemann.policy.model import input_features
from riemann.training.module import RiEMannModule

TINY = {
    "saliency": {"layers": 1, "max_degree": 1, "channels": 4},
    "translation": {"layers": 1, "max_degree": 1, "channels": 4},
    "orientation": {"layers": 1, "max_degree": 1, "channels": 4},
}


def _batch():
    demo = synthetic_demo(seed=1, num_points=256)
    return {
        "xyz": [torch.as_tensor(demo.xyz)],
        "rgb": [torch.as_tensor(demo.rgb)],
        "pose": torch.as_tensor(demo.pose)[None],
    }


def _roi_distances(module, batch, roi_jitter=0.0):
    """Distances to the target of the points of psi1's and of psi2's ROI in training."""
    target = batch["pose"][0, :3, 3].float()
    with torch.no_grad():
        out = module.policy(
            batch["xyz"], batch["rgb"], teacher=TeacherForcing.on(target[None], roi_jitter)
        )
    return [(roi.xyz - target).norm(dim=-1) for roi in (out.roi, out.orientation_roi)]


def test_ground_truth_roi_is_centred_on_the_target_and_jitter_moves_psi1s():
    module = RiEMannModule(model_overrides=TINY)
    batch = _batch()
    r1 = module.policy.config.r1
    for exact in _roi_distances(module, batch):
        assert len(exact) >= module.policy.config.min_roi_points
        assert exact.max() < r1
    torch.manual_seed(0)
    moved, orientation = _roi_distances(module, batch, roi_jitter=0.05)
    assert moved.max() > r1, "a 5 cm jitter should take psi1's ROI beyond r1 of the target"
    assert orientation.max() < r1, "psi2's ROI stays on the target"


def test_pool_centre_follows_the_reference():
    module = RiEMannModule(model_overrides=TINY)
    batch = _batch()
    target = batch["pose"][0, :3, 3].float()
    with torch.no_grad():
        predicted = module.policy(
            batch["xyz"], batch["rgb"], teacher=TeacherForcing.on(target[None])
        )
        exact = module.policy(
            batch["xyz"], batch["rgb"], teacher=TeacherForcing.on(target[None], pool=True)
        )
    o_roi = predicted.orientation_roi
    roi = o_roi.xyz
    near = lambda c: (roi - c).norm(dim=-1) < module.policy.config.r2  # noqa: E731
    vectors = module.policy.orientation(
        roi, input_features(o_roi, torch.float32), o_roi.batch
    ).reshape(-1, 3, 3)

    def axes_pooled_at(centre):
        pooled = vectors[near(centre)].mean(0)
        return (pooled / pooled.norm(dim=-1, keepdim=True)).T

    torch.testing.assert_close(exact.axes[0], axes_pooled_at(target).detach())
    torch.testing.assert_close(predicted.axes[0], axes_pooled_at(predicted.translation[0]).detach())


def test_pool_jitter_moves_psi2s_roi_and_pooling_together_apart_from_psi1s():
    point = torch.zeros(4, 3)
    torch.manual_seed(0)
    plain = TeacherForcing.on(point, roi_jitter=0.01)
    jittered = TeacherForcing.on(point, roi_jitter=0.01, pool_jitter=0.03)
    assert plain.pool_center is None, "without the jitter psi2 pools at psi1's point"
    torch.testing.assert_close(plain.orientation_center, point)
    assert jittered.pool_center is jittered.orientation_center
    offset = jittered.pool_center - point
    assert offset.norm(dim=-1).min() > 0 and offset.abs().max() < 0.03 * 5
    assert not torch.equal(jittered.roi_center, jittered.pool_center), "two draws"


def test_training_with_pool_jitter_pools_off_the_target():
    module = RiEMannModule(model_overrides=TINY, pool_jitter=0.05)
    policy, batch = module.policy, _batch()
    target = batch["pose"][0, :3, 3].float()
    torch.manual_seed(0)
    teacher = TeacherForcing.on(target[None], pool_jitter=0.05)
    with torch.no_grad():
        out = policy(batch["xyz"], batch["rgb"], teacher=teacher)
    pooled = out.orientation_roi.xyz[out.pool_weights > 0]
    assert (pooled - teacher.pool_center).norm(dim=-1).max() < policy.config.r2
    losses = []
    for jitter in (0.0, module.hparams.pool_jitter):
        torch.manual_seed(0)
        with torch.no_grad():
            losses.append(policy.training_loss(batch, module.loss, pool_jitter=jitter))
    assert losses[0]["total"] != losses[1]["total"], "the jitter reaches the loss"
