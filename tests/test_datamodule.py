"""The training data pipeline: the same pre-processing as inference, re-sampling when augmenting."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from matplotlib.colors import rgb_to_hsv

from riemann.data.augment import ColorAugmentation, LocalThinning, TargetMotion
from riemann.data.datamodule import DemoDataset
from riemann.data.pointcloud import PreprocessConfig, preprocess_cloud
from riemann.data.synthetic import synthetic_demo

BUDGET = PreprocessConfig(max_points=128)
SPACED = PreprocessConfig(spacing=0.02, max_points=128)  # 136 points, then the budget


def _demo():
    return synthetic_demo(seed=3, num_points=512)


@pytest.mark.parametrize("config", [BUDGET, SPACED], ids=["budget", "spacing"])
def test_without_augmentation_a_sample_is_what_inference_sees(config):
    demo = _demo()
    item = DemoDataset([demo], config, augment=None)[0]
    xyz, rgb = preprocess_cloud(demo.xyz, demo.rgb, config)
    np.testing.assert_array_equal(item["xyz"].numpy(), xyz)
    np.testing.assert_array_equal(item["rgb"].numpy(), rgb)
    np.testing.assert_array_equal(item["pose"].numpy(), demo.pose)


def test_a_spacing_keeps_an_objects_density_whatever_else_is_in_the_scene():
    """Why the mug's pick thins the cloud by a spacing (docs/recipes.md): a
    farthest-point budget spaces points by the whole scene's area, so that other objects
    thin the target; a spacing, or the voxel grid alone, leave it as it is."""
    rng = np.random.default_rng(0)
    thing = rng.uniform([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1], size=(3000, 3))
    table = np.column_stack([rng.uniform(-1, 1, size=(4000, 2)), np.full(4000, -0.2)])
    clutter = rng.uniform([0.4, 0.4, 0.0], [0.6, 0.6, 0.2], size=(3000, 3))

    def points_on_the_thing(config, *rest):
        xyz = np.vstack([thing, *rest])
        xyz, _ = preprocess_cloud(xyz, np.full_like(xyz, 0.5), config)
        return xyz[np.all(np.abs(xyz - [0, 0, 0.05]) <= 0.05 + 1e-9, axis=1)]

    def counts(config):  # the thing's points beside the table, and beside table and clutter
        return [len(points_on_the_thing(config, *rest)) for rest in ([table], [table, clutter])]

    voxels = PreprocessConfig(voxel_size=0.01)
    np.testing.assert_array_equal(
        points_on_the_thing(voxels, table), points_on_the_thing(voxels, table, clutter)
    )
    alone, beside = counts(PreprocessConfig(voxel_size=0.01, spacing=0.025))
    assert alone > 40 and abs(beside - alone) <= 0.1 * alone
    alone, beside = counts(PreprocessConfig(voxel_size=0.01, max_points=4500))
    assert beside < 0.8 * alone


@pytest.mark.parametrize("config", [BUDGET, SPACED], ids=["budget", "spacing"])
def test_augmentation_draws_new_samples_of_the_same_surfaces(config):
    demo = _demo()
    dataset = DemoDataset([demo], config, augment=ColorAugmentation())
    torch.manual_seed(0)
    a, b = dataset[0]["xyz"].numpy(), dataset[0]["xyz"].numpy()
    assert a.shape == b.shape == (128, 3)
    stored = {tuple(p) for p in demo.xyz.tolist()}
    assert all(tuple(p) in stored for p in a.tolist() + b.tolist())
    shared = len({tuple(p) for p in a.tolist()} & {tuple(p) for p in b.tolist()})
    assert shared < 0.9 * len(a), "two draws gave (almost) the same points"


def _masked_demo():
    """The synthetic demo with its points below the median height marked as the target,
    in one colour, so that voxels never mix target and scene points."""
    demo = _demo()
    demo.target_mask = demo.xyz[:, 2] < np.median(demo.xyz[:, 2])
    demo.rgb = np.where(demo.target_mask[:, None], [0.15, 0.3, 0.85], demo.rgb).astype(np.float32)
    return demo


def test_target_hue_turns_the_target_alone_and_keeps_its_saturation_and_value():
    demo = _masked_demo()
    only_target = ColorAugmentation(
        jitter_std=0, drop_fraction=0, hsv_probability=0, target_hue=0.5
    )
    config = PreprocessConfig(voxel_size=0.01, max_points=128)
    dataset = DemoDataset([demo], config, augment=only_target)
    stored_cloud = dataset.samples[0]  # cropped and voxelised, before the per-step sample
    torch.manual_seed(1)
    hues = []
    for _ in range(4):
        item = dataset[0]
        # The sample's points are the stored ones; look their mask and colour up.
        stored = {tuple(p): i for i, p in enumerate(stored_cloud.xyz.tolist())}
        idx = np.array([stored[tuple(p)] for p in item["xyz"].numpy().tolist()])
        mask, before = stored_cloud.target_mask[idx], stored_cloud.rgb[idx]
        after = item["rgb"].numpy()
        assert mask.any() and (~mask).any()
        np.testing.assert_allclose(after[~mask], before[~mask], atol=1e-6)
        h0, h1 = rgb_to_hsv(before[mask]), rgb_to_hsv(np.clip(after[mask], 0, 1))
        np.testing.assert_allclose(h1[:, 1:], h0[:, 1:], atol=1e-5)
        hues.append(float(np.median(h1[:, 0])))
    assert np.ptp(hues) > 0.05, "the target's hue did not change between samples"


def test_target_motion_turns_the_target_its_pose_and_direction_by_one_motion_and_sets_it_down():
    demo = _masked_demo()
    demo.direction = np.array([0.0, 0.6, 0.8])
    no_colour = ColorAugmentation(jitter_std=0, drop_fraction=0, hsv_probability=0)
    config = PreprocessConfig(crop_side=None)  # no budget: the points keep their order
    dataset = DemoDataset([demo], config, no_colour, target=TargetMotion(probability=1.0))
    before = dataset.samples[0]
    mask = before.target_mask
    torch.manual_seed(0)
    for _ in range(3):
        item = dataset[0]
        xyz, pose = item["xyz"].numpy().astype(np.float64), item["pose"].numpy()
        g = pose @ np.linalg.inv(before.pose)  # the motion the target pose went through
        np.testing.assert_allclose(g[:3, :3] @ g[:3, :3].T, np.eye(3), atol=1e-9)
        assert np.degrees(np.arccos((np.trace(g[:3, :3]) - 1) / 2)) > 1  # it did turn
        np.testing.assert_allclose(xyz[mask], before.xyz[mask] @ g[:3, :3].T + g[:3, 3], atol=1e-5)
        np.testing.assert_allclose(item["direction"].numpy(), g[:3, :3] @ demo.direction, atol=1e-9)
        np.testing.assert_array_equal(xyz[~mask], before.xyz[~mask])
        assert xyz[mask, 2].min() == pytest.approx(before.xyz[mask, 2].min(), abs=1e-5)


def test_target_motion_refuses_a_probability_out_of_range():
    with pytest.raises(ValueError, match="probability must be in"):
        TargetMotion(probability=0.0)


def test_local_thinning_drops_points_from_one_ball_near_the_target_and_keeps_the_rest():
    rng = np.random.default_rng(0)
    xyz = rng.uniform(-0.5, 0.5, size=(20000, 3))
    target = xyz[0] + 1e-4  # the only cloud point within reach: the ball's centre
    thinning = LocalThinning(
        probability=1.0, min_radius=0.1, max_radius=0.1, min_keep=0.3, reach=0.001
    )
    inside = np.linalg.norm(xyz - xyz[0], axis=1) <= 0.1
    shares = []
    for _ in range(20):
        keep = thinning(xyz, target, rng)
        assert keep[~inside].all()
        shares.append(keep[inside].mean())
    assert min(shares) > 0.25 and max(shares) <= 1.0
    assert np.ptp(shares) > 0.3, "the kept share is drawn per sample"
    far = LocalThinning(probability=1.0, reach=0.001)
    assert far(xyz, np.array([5.0, 5.0, 5.0]), rng).all()  # no point within reach


def test_local_thinning_in_the_dataset_keeps_the_label_and_only_stored_points():
    demo = _masked_demo()
    no_colour = ColorAugmentation(jitter_std=0, drop_fraction=0, hsv_probability=0)
    config = PreprocessConfig(crop_side=None)  # no budget: the points keep their order
    thinning = LocalThinning(probability=1.0, min_keep=0.0, max_radius=0.2, reach=1.0)
    dataset = DemoDataset([demo], config, no_colour, thinning=thinning)
    before = dataset.samples[0]
    torch.manual_seed(0)
    sizes = {len(dataset[0]["xyz"]) for _ in range(5)}
    assert max(sizes) < len(before.xyz) and len(sizes) > 1
    item = dataset[0]
    stored = {tuple(p) for p in before.xyz.tolist()}
    assert all(tuple(p) in stored for p in item["xyz"].numpy().tolist())
    np.testing.assert_array_equal(item["pose"].numpy(), before.pose)


@pytest.mark.parametrize(
    "arguments, message",
    [
        ({"probability": 0.0}, "probability must be in"),
        ({"min_radius": 0.2, "max_radius": 0.1}, "min_radius <= max_radius"),
        ({"min_keep": 1.5}, "min_keep must be in"),
    ],
)
def test_local_thinning_refuses_bad_arguments(arguments, message):
    with pytest.raises(ValueError, match=message):
        LocalThinning(**arguments)


@pytest.mark.parametrize(
    "augmentation, named",
    [
        ({"color_augmentation": ColorAugmentation(target_hue=0.5)}, "target_hue"),
        ({"target_motion": TargetMotion()}, "data.target_motion"),
    ],
)
def test_target_augmentations_need_masked_demos(tmp_path, augmentation, named):
    from riemann.data.datamodule import RiEMannDataModule
    from riemann.data.demo import demo_dir, write_demo

    folder = demo_dir(tmp_path, "toy", "pick", "T")
    for seed in range(3):
        demo = synthetic_demo(seed=seed, num_points=64)
        demo.meta = {"seed": seed}
        write_demo(folder / f"episode_{seed:06d}.npz", demo)
    dm = RiEMannDataModule(
        root=str(tmp_path),
        task="toy",
        stage="pick",
        val_fraction=0.34,
        **augmentation,
    )
    with pytest.raises(ValueError, match=f"episode_000000.npz: no target_mask, which .*{named}"):
        dm.setup()


def test_the_data_layer_and_the_simulator_import_without_the_network_package():
    import subprocess
    import sys

    code = (
        "import sys, riemann.data.datamodule, riemann.sim, riemann.demos\n"
        "print(sorted(m for m in sys.modules if m.startswith(('riemann.nn', 'e3nn', "
        "'riemann.policy'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_random_grid_voxelises_each_sample_on_a_new_grid_of_the_same_surfaces():
    """Each sample is another discretisation of the demo in the world frame: its points
    differ from the fixed grid's and from each other, lie within one cell of the recorded
    points, the target's within one cell of the target's, and the pose is the demo's."""
    demo = _masked_demo()
    no_colour = ColorAugmentation(jitter_std=0, drop_fraction=0, hsv_probability=0)
    config = PreprocessConfig(crop_side=None, voxel_size=0.02)
    fixed = DemoDataset([demo], config, no_colour)[0]["xyz"].numpy()
    dataset = DemoDataset([demo], config, no_colour, random_grid=True)
    torch.manual_seed(0)
    items = [dataset[0] for _ in range(3)]
    cell = 0.02 * np.sqrt(3)
    for item in items:
        xyz = item["xyz"].numpy()
        assert 0.75 < len(xyz) / len(fixed) < 1.25
        assert np.linalg.norm(xyz[:, None] - demo.xyz[None], axis=-1).min(1).max() < cell
        assert len(xyz) != len(fixed) or not np.allclose(xyz, fixed)
        target = np.all(np.isclose(item["rgb"].numpy(), [0.15, 0.3, 0.85], atol=1e-6), axis=1)
        near = np.linalg.norm(xyz[target, None] - demo.xyz[demo.target_mask][None], axis=-1)
        assert target.any() and near.min(1).max() < cell
        np.testing.assert_array_equal(item["pose"].numpy(), demo.pose)
    first, second = (item["xyz"].numpy() for item in items[:2])
    assert len(first) != len(second) or not np.allclose(first, second)


def test_random_grid_needs_augmentation_and_a_voxel_grid():
    with pytest.raises(ValueError, match="random_grid needs augmentation on"):
        DemoDataset([_demo()], PreprocessConfig(voxel_size=0.02), None, random_grid=True)
    with pytest.raises(ValueError, match="random_grid needs .* a preprocess.voxel_size"):
        DemoDataset([_demo()], PreprocessConfig(), ColorAugmentation(), random_grid=True)
