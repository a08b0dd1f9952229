"""The PointNet++ baseline: not equivariant (where RiEMann is, on the same clouds), trained
on rigidly moved demos, and behind the same contract as RiEMann (config, checkpoint,
predict, the training CLI)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from riemann.data.augment import ColorAugmentation, PoseAugmentation
from riemann.data.datamodule import DemoDataset
from riemann.data.demo import Demo
from riemann.data.pointcloud import PreprocessConfig
from riemann.fit import main
from riemann.geometry import apply, random_pose
from riemann.policy import (
    LossConfig,
    PointNetPolicy,
    RiEMannPolicy,
    load_policy,
    policy_from_checkpoint,
    policy_from_yaml,
)
from riemann.policy.config import CONF_DIR
from riemann.training.module import RiEMannModule, _plain

from .helpers import float64_default

BASELINE = "conf/model/pointnet2.yaml"
SMALL = {
    "sa1": {"centres": 64, "radius": 0.04, "max_neighbors": 16, "channels": [16, 16]},
    "sa2": {"centres": 16, "radius": 0.1, "max_neighbors": 16, "channels": [16, 32]},
    "global_channels": 32,
    "head_channels": 32,
}


def scene(n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    xyz = 0.15 * torch.rand(n, 3, generator=generator, dtype=torch.float64)
    return xyz, torch.rand(n, 3, generator=generator, dtype=torch.float64)


def equivariance_error(policy, xyz, rgb, g) -> float:
    """Largest distance between the predicted poses of moved clouds and the moved
    prediction of the original cloud."""
    clouds = [xyz] + [apply(g[i], xyz) for i in range(len(g))]
    with torch.no_grad():
        pose = policy(clouds, [rgb] * len(clouds)).pose
    return float((pose[1:] - g @ pose[0]).abs().max())


def test_the_baseline_is_not_equivariant_where_riemann_is(generator):
    """The same rigid motions of the same cloud: RiEMann's poses move with the cloud to
    round-off, the baseline's do not."""
    with float64_default():
        baseline = policy_from_yaml(BASELINE, SMALL).double().eval()
        riemann = RiEMannPolicy.from_yaml("conf/model/cpu.yaml").double().eval()
    xyz, rgb = scene(160, generator)
    g = random_pose(4, translation_scale=0.5, generator=generator)
    assert isinstance(baseline, PointNetPolicy)
    assert equivariance_error(riemann, xyz, rgb, g) < 1e-9
    assert equivariance_error(baseline, xyz, rgb, g) > 1e-2


def demo(seed: int, direction: bool = True) -> Demo:
    rng = np.random.default_rng(seed)
    pose = np.eye(4)
    pose[:3, 3] = [0.05, 0.02, 0.1]
    return Demo(
        xyz=0.2 * rng.random((300, 3)),
        rgb=rng.random((300, 3)),
        pose=pose,
        direction=np.array([0.0, 0.0, 1.0]) if direction else None,
        meta={},
    )


def test_pose_augmentation_moves_cloud_pose_and_direction_by_one_rigid_motion():
    """Two draws of one sample differ by a rigid motion (not the identity) that carries
    the cloud, the target pose and the direction alike."""
    keep_all = PreprocessConfig(crop_side=None)
    no_colour = ColorAugmentation(jitter_std=0, drop_fraction=0, hsv_probability=0)
    dataset = DemoDataset([demo(0)], keep_all, no_colour, PoseAugmentation())
    torch.manual_seed(0)
    a, b = dataset[0], dataset[0]
    xa, xb = a["xyz"].double(), b["xyz"].double()
    # The motion from draw a to draw b, from their target poses.
    g = b["pose"] @ torch.linalg.inv(a["pose"])
    assert not torch.allclose(g, torch.eye(4, dtype=g.dtype), atol=1e-2)
    torch.testing.assert_close(apply(g, xa), xb, atol=1e-5, rtol=0)
    torch.testing.assert_close(g[:3, :3] @ a["direction"], b["direction"])
    R = g[:3, :3]
    torch.testing.assert_close(R.T @ R, torch.eye(3, dtype=R.dtype))
    assert torch.det(R) == pytest.approx(1.0)
    # Without it, and in validation, samples are the demo as recorded.
    plain = DemoDataset([demo(0)], keep_all, no_colour)[0]
    torch.testing.assert_close(plain["pose"], torch.as_tensor(demo(0).pose))


@pytest.mark.parametrize(
    "bad", [{"max_angle_deg": 190.0}, {"max_angle_deg": -1.0}, {"max_shift": -0.1}]
)
def test_pose_augmentation_refuses_out_of_range_options(bad):
    with pytest.raises(ValueError, match="pose augmentation"):
        PoseAugmentation(**bad)


def test_a_baseline_checkpoint_loads_as_the_baseline_and_predicts_the_same():
    module = RiEMannModule(model_config=BASELINE, model_overrides={**SMALL, "direction": True})
    checkpoint = {"state_dict": module.state_dict()}
    module.on_save_checkpoint(checkpoint)
    policy = policy_from_checkpoint(checkpoint, "test.ckpt")
    assert isinstance(policy, PointNetPolicy) and policy.config.direction
    rng = np.random.default_rng(0)
    xyz, rgb = 0.2 * rng.random((400, 3)), rng.random((400, 3))
    ours, theirs = policy.predict(xyz, rgb), module.policy.eval().predict(xyz, rgb)
    np.testing.assert_allclose(ours["pose"], theirs["pose"])
    np.testing.assert_allclose(ours["direction"], theirs["direction"])
    R = ours["pose"][:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-5)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-5)


def test_unknown_policy_names_are_refused_with_the_choices(tmp_path):
    with pytest.raises(
        ValueError, match=r"x\.ckpt: policy must be one of \['pointnet2', 'riemann'\]"
    ):
        policy_from_checkpoint({"policy": "pointnet3", "state_dict": {}}, "x.ckpt")
    path = tmp_path / "model.yaml"
    path.write_text("policy: pointnet3\n")
    with pytest.raises(ValueError, match="model.yaml: policy must be one of"):
        policy_from_yaml(path)
    path.write_text("policy: pointnet2\nr1: 0.1\n")  # RiEMann's option in a baseline's YAML
    with pytest.raises(ValueError, match=r"model.yaml: unknown key\(s\) \['r1'\]"):
        policy_from_yaml(path)


def test_riemann_only_training_options_are_refused_not_ignored():
    policy = policy_from_yaml(BASELINE, SMALL)
    d = demo(1)
    batch = {
        "xyz": [torch.as_tensor(d.xyz, dtype=torch.float32)],
        "rgb": [torch.as_tensor(d.rgb, dtype=torch.float32)],
        "pose": torch.as_tensor(d.pose)[None],
    }
    terms = policy.training_loss(batch, LossConfig(heatmap_weight=0.1))
    assert {"translation", "rotation", "heatmap", "total"} <= set(terms)
    with pytest.raises(ValueError, match="roi_jitter"):
        policy.training_loss(batch, LossConfig(), roi_jitter=0.01)
    with pytest.raises(ValueError, match="pool_jitter"):
        policy.training_loss(batch, LossConfig(), pool_jitter=0.01)
    with pytest.raises(ValueError, match="axis_field_weight"):
        policy.training_loss(batch, LossConfig(axis_field_weight=1.0))


def test_the_training_cli_trains_the_baseline_from_its_recipe(synthetic_root, tmp_path):
    """The baseline's recipe through ``riemann.fit``, on the synthetic fixture: the
    checkpoint is a baseline's and was trained on rigidly moved samples."""
    main(
        [
            f"--config={CONF_DIR / 'recipe' / 'pointnet2.yaml'}",
            "--trainer.max_epochs=2",
            "--trainer.enable_progress_bar=false",
            f"--trainer.default_root_dir={tmp_path}",
            "--trainer.logger=false",
            f"--data.root={synthetic_root}",
            "--data.task=synthetic_mug",
            "--data.stage=grasp_rim",
            "--data.simulated_episodes=0",
            "--data.synthetic_episodes=0",
            "--data.val_fraction=0.2",
        ]
    )
    last = tmp_path / "checkpoints" / "last.ckpt"
    ckpt = torch.load(last, weights_only=True)
    assert ckpt["policy"] == "pointnet2"
    assert ckpt["datamodule_hyper_parameters"]["pose_augmentation"]["max_angle_deg"] == 180
    assert _plain(ckpt["policy_config"])["sa1"]["centres"] == 512
    policy = load_policy(last)
    assert isinstance(policy, PointNetPolicy)
    rng = np.random.default_rng(0)
    assert policy.predict(0.2 * rng.random((600, 3)), rng.random((600, 3)))["pose"].shape == (4, 4)
