"""The simulator's API on real SAPIEN scenes (render, physics, errors); kept fast."""

from __future__ import annotations

import numpy as np
import pytest

from riemann.assets import TRAIN_MUGS, MeshFileError, mug_parts, write_parts_obj
from riemann.sim import RenderDeviceError, builder, make
from riemann.sim.builder import physx_body
from riemann.sim.cameras import CROP_SIDE

SEED = 100_000


@pytest.fixture(scope="module")
def mug_env():
    return make("mug_on_rack", "T", SEED)


@pytest.fixture(scope="module")
def mug_cloud(mug_env):
    return mug_env.observe_labelled()


def test_observation_is_a_coloured_world_cloud(mug_env, mug_cloud):
    xyz, rgb = mug_cloud.xyz, mug_cloud.rgb
    assert xyz.shape == (8192, 3) and rgb.shape == (8192, 3)
    assert xyz.dtype == np.float32 and rgb.dtype == np.float32
    assert rgb.min() >= 0 and rgb.max() <= 1
    assert np.abs(xyz).max() <= CROP_SIDE / 2 + 1e-6
    assert len(np.unique(xyz, axis=0)) == len(xyz)
    on_mug = (mug_cloud.ids == mug_env.target_id).sum()
    assert on_mug >= 300, f"only {on_mug} points on the mug"
    arm = [li.entity.per_scene_id for li in mug_env.arm.get_links()]
    assert np.isin(mug_cloud.ids, arm).sum() > 300  # the robot is in the cloud


def test_the_plane_and_the_faucet_keep_300_points_too():
    for task in ("plane_on_shelf", "turn_faucet"):
        env = make(task, "T", SEED)
        cloud = env.observe_labelled()
        on_target = np.isin(cloud.ids, list(env.target_ids())).sum()
        assert on_target >= 300, f"{task}: only {on_target} points on the target"


def test_same_seed_same_cloud_other_seed_other_cloud(mug_cloud):
    xyz, rgb = make("mug_on_rack", "T", SEED).observe()
    np.testing.assert_array_equal(xyz, mug_cloud.xyz)
    np.testing.assert_array_equal(rgb, mug_cloud.rgb)
    other, _ = make("mug_on_rack", "T", SEED + 1).observe()
    assert not np.array_equal(other, xyz)


def test_collision_shapes_are_the_convex_parts(mug_env):
    shapes = physx_body(mug_env.task.mug).get_collision_shapes()
    assert len(shapes) == len(mug_env.task.target_parts) >= 20


def test_bad_poses_and_stage_order_are_refused(mug_env):
    pose = mug_env.expert("pick")["pose"]
    scaled = pose.copy()
    scaled[:3, :3] *= 2
    with pytest.raises(ValueError, match="rigid 4x4 transform.*orthonormal"):
        mug_env.execute("pick", scaled)
    mirrored = pose.copy()
    mirrored[:3, 0] *= -1
    with pytest.raises(ValueError, match="det"):
        mug_env.execute("pick", mirrored)
    with pytest.raises(ValueError, match="expected 'pick', got 'place'"):
        mug_env.execute("place", pose)
    with pytest.raises(ValueError, match="unknown stage 'grasp'"):
        mug_env.expert("grasp")


def test_expert_pick_and_place_succeed_in_physics():
    env = make("mug_on_rack", "T", SEED + 2)
    assert env.stages == ("pick", "place")
    for stage in env.stages:
        res = env.execute(stage, env.expert(stage)["pose"])
        assert res["success"], res


def test_a_pose_far_off_fails_with_a_reason():
    env = make("mug_on_rack", "T", SEED + 3)
    pose = env.expert("pick")["pose"]
    pose[:3, 3] += [0.0, 0.0, 0.06]  # above the rim: the fingers close on air
    res = env.execute("pick", pose)
    assert not res["success"] and "missed grasp" in res["reason"]


def test_turn_calls_the_direction_with_a_fresh_cloud_every_step():
    env = make("turn_faucet", "T", SEED)
    assert env.execute("grasp", env.expert("grasp")["pose"])["success"]
    calls = []

    def policy(xyz, rgb):
        calls.append(xyz.shape)
        return env.expert_direction()  # stands in for a policy reading the cloud

    res = env.execute("turn", env.expert("turn")["pose"], policy)
    assert res["success"], res
    assert len(calls) >= 3 and all(c == (8192, 3) for c in calls)


def test_unknown_task_setting_and_bad_mesh_files(tmp_path):
    with pytest.raises(ValueError, match="unknown task 'cup'"):
        make("cup", "T", 0)
    with pytest.raises(ValueError, match="unknown setting 'XX'"):
        make("mug_on_rack", "XX", 0)
    bad = tmp_path / "broken.obj"
    bad.write_text("v 0 0 0\nf 1 1 1\n")
    with pytest.raises(MeshFileError, match="broken.obj"):
        make("mug_on_rack", "T", 0, user_mesh=str(bad))
    with pytest.raises(MeshFileError, match="no such mesh file"):
        make("plane_on_shelf", "T", 0, user_mesh=str(tmp_path / "missing.stl"))


def test_a_user_mesh_file_replaces_the_target(tmp_path):
    path = tmp_path / "my_mug.obj"
    parts = mug_parts(TRAIN_MUGS["blue"])
    write_parts_obj(parts, str(path))
    env = make("mug_on_rack", "T", SEED, user_mesh=str(path))
    assert len(physx_body(env.task.mug).get_collision_shapes()) == len(parts)
    for stage in env.stages:  # grasp and hang points are measured on the user's mesh
        res = env.execute(stage, env.expert(stage)["pose"])
        assert res["success"], res


def test_missing_vulkan_device_says_how_to_install_the_driver(monkeypatch):
    def no_device():
        raise RuntimeError("failed to find a rendering device")

    monkeypatch.setattr(builder.sapien, "Scene", no_device)
    with pytest.raises(RenderDeviceError, match="mesa-vulkan-drivers"):
        builder.create_scene()


def test_a_table6_mug_can_be_forced_into_a_setting():
    env = make("mug_on_rack", "NP", SEED, instance="flat")
    assert env.meta("pick")["instance"] == "flat"
    assert env.meta("pick")["instance_params"]["height"] == 0.09
    with pytest.raises(ValueError, match="unknown instance 'huge'.*original, flat"):
        make("mug_on_rack", "NP", SEED, instance="huge")


def test_the_table_share_splits_the_budget_between_table_and_scene():
    from riemann.sim.cameras import Cloud, downsample

    rng = np.random.default_rng(0)
    r, a = np.sqrt(rng.uniform(0.3**2, 0.7**2, 40000)), rng.uniform(0, np.pi, 40000)
    table = np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(r)], axis=1)  # semicircle
    ball = rng.normal(size=(20000, 3))
    ball = 0.12 * ball / np.linalg.norm(ball, axis=1, keepdims=True) + [0.5, 0.2, 0.2]
    xyz = np.concatenate([table, ball]).astype(np.float32)
    ids = np.r_[np.zeros(len(table), int), np.ones(len(ball), int)]
    cloud = Cloud(xyz, np.full_like(xyz, 0.5), ids)
    shared = downsample(cloud, 1000, table_share=0.2)
    plain = downsample(cloud, 1000, table_share=None)
    assert len(shared.xyz) == len(plain.xyz) == 1000
    assert (shared.ids == 0).sum() == 200
    assert (shared.ids == 1).sum() > 3 * (plain.ids == 1).sum()


@pytest.mark.parametrize("seed", [0, 100_002])
def test_the_plane_hangs_level_in_the_experts_grasp(seed):
    # Taken 4.5 cm ahead of its centre of mass, the plane pivoted between the fingers by
    # 45 degrees in these two episodes, and the place target moved with it.
    env = make("plane_on_shelf", "T", seed)
    assert env.execute("pick", env.expert("pick")["pose"])["success"]
    task = env.task
    in_hand = np.linalg.inv(task.gripper.tcp_pose()) @ task.target_pose()
    drift = in_hand[:3, :3] @ task.grasp()[:3, :3]  # identity if it hangs as grasped
    angle = np.degrees(np.arccos(np.clip((np.trace(drift) - 1) / 2, -1, 1)))
    assert angle < 10, f"the plane pivoted by {angle:.0f} degrees in the grasp"


@pytest.mark.parametrize("up", [-0.005, 0.005])
def test_a_plane_grasp_5_mm_off_in_height_still_holds_through_the_place(up):
    # At 0.6 body heights a grasp 3 mm too high closed on the upper chamfer and the plane
    # slid out in the carry; a learnt pick is about 1 cm off.
    env = make("plane_on_shelf", "T", SEED)
    grasp = env.expert("pick")["pose"].copy()
    grasp[:3, 3] -= up * grasp[:3, 2]  # the approach axis points down
    assert env.execute("pick", grasp)["success"]
    assert env.execute("place", env.expert("place")["pose"])["success"]


@pytest.mark.parametrize("seed", [100_000, 100_001, 100_003])
def test_a_plane_place_8_mm_low_still_slides_in_over_the_front_rail(seed):
    # With the goal 5 mm above the rails (task version 3) a place 5 mm low failed in 7 of
    # 10 episodes: a trained pick holds the fuselage 2-7 mm higher than the expert's, so the
    # plane hung that much lower than in every place demonstration.
    env = make("plane_on_shelf", "T", seed)
    assert env.execute("pick", env.expert("pick")["pose"])["success"]
    place = env.expert("place")["pose"].copy()
    place[:3, 3] -= 0.008 * env.task.shelf_pose[:3, 2]
    outcome = env.execute("place", place)
    assert outcome["success"], outcome["reason"]
