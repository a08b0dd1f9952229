"""The registration refinement: it mends a near prediction, is equivariant, distrusts
large corrections, and travels with the checkpoint."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from riemann.data.demo import Demo, demo_dir, write_demo
from riemann.geometry import geodesic_distance
from riemann.policy import RiEMannPolicy, load_policy
from riemann.policy.registration import (
    CHECKPOINT_KEY,
    HELD_KEY,
    MAX_DISTANCE,
    Refinement,
    RegistrationTemplate,
    dominant_plane,
    held_template,
    in_hand,
    local_points,
)
from riemann.policy.templates import main, templates_of_checkpoint, write_checkpoint_entries
from riemann.training.module import RiEMannModule

GRASP = np.eye(4)
GRASP[:3, 3] = [0.0213, 0.0017, 0.0531]  # the target in the object frame, off voxel edges


def box_surface(rng, lo, hi, n) -> np.ndarray:
    """``n`` points on the faces of the box ``lo``..``hi``, spread by face area."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    size = hi - lo
    areas = np.array([size[1] * size[2], size[0] * size[2], size[0] * size[1]])
    axis = rng.choice(3, size=n, p=areas / areas.sum())
    points = lo + rng.random((n, 3)) * size
    side = rng.integers(2, size=n)
    points[np.arange(n), axis] = np.where(side, hi[axis], lo[axis])
    return points


def object_points(rng) -> np.ndarray:
    """An L of two boxes (no symmetry), 10 x 6 x 6 cm, in its own frame (base at z 0)."""
    return np.concatenate(
        [
            box_surface(rng, [-0.05, -0.03, 0.0], [0.05, 0.03, 0.02], 2500),
            box_surface(rng, [0.02, -0.03, 0.02], [0.05, 0.03, 0.06], 1500),
        ]
    )


def scene(rng, yaw: float, tipped: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The object on a table (z = 0) and the target pose: upright and turned by ``yaw``,
    or lying on its side (what the demos never show)."""
    rotation = Rotation.from_euler("z", yaw)
    if tipped:
        rotation = rotation * Rotation.from_euler("x", np.pi / 2)
    pose = np.eye(4)
    pose[:3, :3] = rotation.as_matrix()
    pose[:3, 3] = [0.1, -0.05, 0.0]
    points = object_points(rng) @ pose[:3, :3].T + pose[:3, 3]
    pose[2, 3] -= points[:, 2].min()  # resting on the table
    points[:, 2] -= points[:, 2].min()
    table = np.c_[rng.uniform(-0.2, 0.4, (6000, 2)), np.zeros(6000)]
    return np.concatenate([points, table]), pose @ GRASP


def moved(pose: np.ndarray, angle_deg: float, distance: float, rng) -> np.ndarray:
    """``pose`` turned about a random axis through its origin and shifted."""
    axis = rng.normal(size=3)
    out = pose.copy()
    out[:3, :3] = (
        pose[:3, :3]
        @ Rotation.from_rotvec(np.radians(angle_deg) * axis / np.linalg.norm(axis)).as_matrix()
    )
    shift = rng.normal(size=3)
    out[:3, 3] += distance * shift / np.linalg.norm(shift)
    return out


@pytest.fixture(scope="module")
def template() -> RegistrationTemplate:
    rng = np.random.default_rng(0)
    demos = [scene(rng, yaw) for yaw in (0.0, 2.0, 4.0)]
    return RegistrationTemplate.from_demos([d[0] for d in demos], [d[1] for d in demos], 0.15)


def test_the_table_is_dropped_and_the_object_kept():
    cloud, pose = scene(np.random.default_rng(1), 0.3)
    local = local_points(cloud, pose, np.zeros(3), 0.15)
    world = local @ pose[:3, :3].T + pose[:3, 3]
    assert world[:, 2].min() > 0.005  # no table point left
    assert world[:, 2].max() == pytest.approx(0.06, abs=0.004)  # the L's top kept


def test_points_on_a_line_have_no_plane():
    line = np.outer(np.linspace(0.0, 0.1, 50), [1.0, 2.0, 3.0])
    assert not dominant_plane(line).any()


def test_a_near_prediction_of_a_pose_the_demos_never_showed_is_mended(template):
    """Rotation and the position across the approach axis come from the registration; the
    depth along the approach axis stays the prediction's."""
    rng = np.random.default_rng(2)
    cloud, truth = scene(rng, 1.0, tipped=True)
    prediction = moved(truth, 12.0, 0.0, rng)
    prediction[:3, 3] += truth[:3, :3] @ [0.012, -0.008, 0.006]  # across, across, depth
    result = template.refine(cloud, prediction)
    assert result.accepted and result.fitness > 0.6  # its bottom is new to the demos
    assert result.angle_deg == pytest.approx(12.0, abs=1.0)
    angle = np.degrees(Rotation.from_matrix(truth[:3, :3].T @ result.pose[:3, :3]).magnitude())
    assert angle < 1.0
    offset = result.pose[:3, :3].T @ (result.pose[:3, 3] - truth[:3, 3])
    assert np.abs(offset[:2]).max() < 0.002
    depth = result.pose[:3, 2] @ (result.pose[:3, 3] - prediction[:3, 3])
    assert depth == pytest.approx(0.0, abs=1e-12)
    # without keep_depth (a place, whose template is the receiver) the depth is mended too
    full = template.refine(cloud, prediction, keep_depth=False)
    np.testing.assert_allclose(full.pose[:3, :3], result.pose[:3, :3], atol=1e-12)
    assert np.linalg.norm(full.pose[:3, 3] - truth[:3, 3]) < 0.002


def test_the_refinement_is_equivariant_to_rigid_motions(template):
    """The scene and the prediction moved together give the refined pose moved, float64."""
    rng = np.random.default_rng(3)
    cloud, truth = scene(rng, 0.7, tipped=True)
    prediction = moved(truth, 8.0, 0.01, rng)
    base = template.refine(cloud, prediction).pose
    for _ in range(3):
        g = np.eye(4)
        g[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        g[:3, 3] = rng.normal(size=3)
        turned = template.refine(cloud @ g[:3, :3].T + g[:3, 3], g @ prediction).pose
        np.testing.assert_allclose(turned, g @ base, atol=1e-8)


def test_the_turn_that_fits_the_demos_wins_over_a_wrong_majority(template):
    """refine_turns: five turns agree on a reading turned 120 degrees about the approach
    axis, two are near the truth; registration keeps the two, refined, and the result
    moves with the scene (float64)."""
    from riemann.policy.turns import agreeing_poses, mean_pose

    rng = np.random.default_rng(11)
    cloud, truth = scene(rng, 0.4, tipped=True)
    wrong = truth.copy()
    wrong[:3, :3] = truth[:3, :3] @ Rotation.from_euler("z", 120, degrees=True).as_matrix()
    candidates = np.array(
        [moved(wrong, 3.0, 0.003, rng) for _ in range(5)]
        + [moved(truth, 8.0, 0.005, rng) for _ in range(2)]
    )
    majority = mean_pose(candidates[agreeing_poses(candidates)])
    assert geodesic_distance(template.refine(cloud, majority).pose, truth) > 1.0
    result = template.refine_turns(cloud, candidates, majority)
    assert result.accepted and geodesic_distance(result.pose, truth) < 0.03
    g = np.eye(4)
    g[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    g[:3, 3] = rng.normal(size=3)
    turned = template.refine_turns(cloud @ g[:3, :3].T + g[:3, 3], g @ candidates, g @ majority)
    np.testing.assert_allclose(turned.pose, g @ result.pose, atol=1e-8)
    one = template.refine_turns(cloud, candidates[5:6], majority)  # one turn: refine it
    np.testing.assert_allclose(one.pose, template.refine(cloud, candidates[5]).pose, atol=1e-9)
    sphere = rng.normal(size=(3000, 3))
    sphere = 0.04 * sphere / np.linalg.norm(sphere, axis=1, keepdims=True) + truth[:3, 3]
    none = template.refine_turns(sphere, candidates, majority)  # nothing fits: the average
    assert not none.accepted and np.array_equal(none.pose, majority)


def test_a_large_correction_or_a_poor_fit_keeps_the_prediction(template):
    rng = np.random.default_rng(4)
    cloud, truth = scene(rng, 0.2)
    far = truth.copy()
    far[:3, 3] += [0.0, 0.0, 0.028]  # ICP finds the truth, 2.8 cm away: trusted
    assert template.refine(cloud, far).accepted
    farther = truth.copy()
    farther[:3, 3] += [0.0, 0.0, 0.045]  # ICP still finds it, but it moved too far
    result = template.refine(cloud, farther)
    assert result.distance > MAX_DISTANCE and not result.accepted
    assert np.array_equal(result.pose, farther)
    sphere = rng.normal(size=(3000, 3))
    sphere = 0.04 * sphere / np.linalg.norm(sphere, axis=1, keepdims=True) + truth[:3, 3]
    result = template.refine(sphere, truth)  # another object: few points fit
    assert not result.accepted and np.array_equal(result.pose, truth)


def test_fit_on_demo_files_builds_the_template_and_the_checkpoint_carries_it(tmp_path):
    """A policy's template from its training demos, written into and read from its
    checkpoint; predict refines with it unless told not to."""
    rng = np.random.default_rng(5)
    root = tmp_path / "data"
    folder = demo_dir(root, "mug_on_rack", "pick", "T")
    files = []
    for i, yaw in enumerate((0.0, 2.0, 4.0)):
        cloud, pose = scene(rng, yaw)
        files.append(f"episode_{i:06d}.npz")
        write_demo(folder / files[-1], Demo(cloud, np.full_like(cloud, 0.5), pose, None, {}))
    module = RiEMannModule("conf/model/cpu.yaml", {"r1": 0.15})
    checkpoint = {
        "state_dict": module.state_dict(),
        "demos": {"task": "mug_on_rack", "stage": "pick", "setting": "T", "files": files},
    }
    module.on_save_checkpoint(checkpoint)
    assert CHECKPOINT_KEY not in checkpoint  # not trained: no template yet
    path = tmp_path / "pick.ckpt"
    torch.save(checkpoint, path)
    assert load_policy(path).template is None
    assert main([str(path), "--data", str(root)]) == 0
    policy = RiEMannPolicy.load(path)
    expected = templates_of_checkpoint(path, root).template
    np.testing.assert_allclose(policy.template.points, expected.points, atol=1e-7)
    assert policy.template.radius == 0.15
    assert policy.held_template is None  # a pick starts with an empty hand
    assert HELD_KEY not in torch.load(path, weights_only=True)

    cloud, truth = scene(rng, 1.0, tipped=True)
    rgb = np.full_like(cloud, 0.5)
    plain = policy.predict(cloud, rgb, refine=False)
    refined = policy.predict(cloud, rgb)
    expected = policy.template.refine(cloud, plain["pose"]).pose
    np.testing.assert_allclose(refined["pose"], expected, atol=1e-12)
    np.testing.assert_array_equal(refined["saliency_point"], plain["saliency_point"])


def test_a_checkpoint_without_its_demos_or_with_a_broken_template_is_named(tmp_path, template):
    module = RiEMannModule("conf/model/cpu.yaml")
    checkpoint = {"state_dict": module.state_dict()}
    module.on_save_checkpoint(checkpoint)
    path = tmp_path / "bare.ckpt"
    torch.save(checkpoint, path)
    with pytest.raises(ValueError, match="bare.ckpt: no 'demos' record"):
        templates_of_checkpoint(path)
    checkpoint["demos"] = {"task": "mug_on_rack", "stage": "pick", "setting": "T"}
    checkpoint["demos"] |= {"seeds": [3, 4], "files": ["episode_000003.npz", "episode_000004.npz"]}
    torch.save(checkpoint, path)
    with pytest.raises(FileNotFoundError, match="--episodes 2 --seed 3 --out"):
        templates_of_checkpoint(path, tmp_path)
    for key in (CHECKPOINT_KEY, HELD_KEY):
        write_checkpoint_entries(
            path, {CHECKPOINT_KEY: template.state(), HELD_KEY: template.state()}
        )
        broken = torch.load(path, weights_only=True)
        broken[key]["points"] = torch.zeros(5, 2)
        torch.save(broken, path)
        with pytest.raises(ValueError, match=rf"bare.ckpt: {key} needs points \(M, 3\)"):
            load_policy(path)


def held_scene(rng, slip: np.ndarray, yaw: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The L held in the air by a hand at ``tcp`` (turned by ``yaw``), ``slip`` (4, 4)
    from the grasp: the hand sits at ``slip`` in the grasp frame of the object."""
    tcp = np.eye(4)
    tcp[:3, :3] = Rotation.from_euler("xyz", [2.8, 0.3, -1.1 + yaw]).as_matrix()
    tcp[:3, 3] = [0.1, 0.2, 0.45]
    frame = tcp @ np.linalg.inv(slip)  # the object's grasp frame
    obj = frame @ np.linalg.inv(GRASP)
    points = object_points(rng)
    points = points[points[:, 2] > 0.01]  # what the hand does not hide
    return points @ obj[:3, :3].T + obj[:3, 3], tcp


def slip_of(rotvec, shift) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    out[:3, 3] = shift
    return out


DEMO_SLIP = slip_of([0.0, 0.0, 0.14], [0.004, 0.0, 0.0])  # 8 degrees: the demos' hold


def holding_demos(rng) -> list[Demo]:
    """Place demos that start with the L in the hand, held at :data:`DEMO_SLIP`, the
    hand's own points (``hand_mask``) around its TCP."""
    demos = []
    for yaw in (0.0, 2.0, 4.0):
        cloud, tcp = held_scene(rng, DEMO_SLIP, yaw)
        hand = tcp[:3, 3] + 0.01 * rng.normal(size=(300, 3))
        xyz = np.concatenate([cloud, hand])
        mask = np.r_[np.zeros(len(cloud), bool), np.ones(len(hand), bool)]
        meta = {"holds": "pick"}
        demos.append(Demo(xyz, np.full_like(xyz, 0.5), np.eye(4), None, meta, None, mask, tcp))
    return demos


@pytest.fixture(scope="module")
def held() -> RegistrationTemplate:
    return held_template(holding_demos(np.random.default_rng(8)), 0.15)


def test_only_demos_that_hold_the_object_and_record_the_hand_make_a_held_template():
    demos = holding_demos(np.random.default_rng(9))
    template = held_template(demos, 0.15)
    local = (demos[0].xyz[~demos[0].hand_mask] - demos[0].tcp_pose[:3, 3]) @ demos[0].tcp_pose[
        :3, :3
    ]
    # In the hand's frame, without the hand: every template point lies on the object.
    distance = np.linalg.norm(template.points[:, None] - local[None], axis=-1).min(1)
    assert len(template.points) > 500 and distance.max() < 0.006
    demos[1].meta = {}
    with pytest.warns(UserWarning, match="1 of 3 demos do not record the hand"):
        assert held_template(demos, 0.15) is None  # a demo that starts with an empty hand
    demos = holding_demos(np.random.default_rng(9))
    demos[2].tcp_pose = None
    with pytest.warns(UserWarning, match="not corrected for how the hand holds it"):
        assert held_template(demos, 0.15) is None  # a demo that does not record the hand
    for demo in demos:
        demo.meta = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert held_template(demos, 0.15) is None  # a pick's demos: nothing held, no warning


def test_a_held_object_that_turned_in_the_hand_moves_the_place_with_it(held):
    """in_hand: held at ``slip`` where the demos held it at DEMO_SLIP, the hand goes to
    pose inv(DEMO_SLIP) slip; held as the demos held it, the pose stays."""
    rng = np.random.default_rng(6)
    slip = slip_of([0.05, -0.1, 0.25], [0.008, -0.005, 0.0])  # 16 degrees
    cloud, tcp = held_scene(rng, slip, yaw=1.0)
    place = np.eye(4)
    place[:3, 3] = [0.3, -0.2, 0.6]
    moved = in_hand(place, held, cloud, tcp)
    expected = place @ np.linalg.inv(DEMO_SLIP) @ slip
    assert moved.accepted and geodesic_distance(moved.pose, expected) < 0.02
    assert geodesic_distance(place, expected) > 0.15  # the place itself is 11 degrees off
    assert geodesic_distance(place @ slip, expected) > 0.1  # the whole slip counts it twice
    cloud, tcp = held_scene(rng, DEMO_SLIP, yaw=3.0)
    assert geodesic_distance(in_hand(place, held, cloud, tcp).pose, place) < 0.01
    far = in_hand(place, held, cloud + [0.0, 0.0, 0.5], tcp)  # nothing in the hand
    assert not far.accepted and np.array_equal(far.pose, place)


def test_a_hold_turned_far_about_the_approach_axis_is_found(held):
    """refine_hold: an object grasped 120 degrees along from the demos' hold about the
    hand's approach axis (another point of a round rim) is found by the turned starts,
    where ICP from the demos' hold stays near it."""
    rng = np.random.default_rng(11)
    slip = DEMO_SLIP @ slip_of([0.0, 0.0, np.radians(120.0)], [0.0, 0.0, 0.0])
    cloud, tcp = held_scene(rng, slip, yaw=2.5)
    place = np.eye(4)
    place[:3, 3] = [0.3, -0.2, 0.6]
    expected = place @ np.linalg.inv(DEMO_SLIP) @ slip
    moved = in_hand(place, held, cloud, tcp)
    assert moved.accepted and moved.angle_deg > 100.0
    assert geodesic_distance(moved.pose, expected) < 0.02
    alone = held.refine(cloud, tcp, max_angle_deg=180.0).pose  # ICP from the demos' hold
    assert geodesic_distance(place @ np.linalg.inv(alone) @ tcp, expected) > 0.5


def test_a_place_network_is_corrected_by_its_held_template_when_refined(held):
    """predict given the hand (pose and points) moves a holding stage's pose by its held
    template, on the scene without the hand's points, and NetworkPolicy gives it the
    observed hand; not when the stage is not refined or in_hand is off."""
    from types import SimpleNamespace

    from riemann.evaluation.networks import NetworkPolicy

    rng = np.random.default_rng(7)
    cloud, tcp = held_scene(rng, slip_of([0.0, 0.0, 0.3], [0.0, 0.0, 0.0]))
    hand = tcp[:3, 3] + 0.01 * rng.normal(size=(300, 3))  # points on the fingers
    xyz = np.concatenate([cloud, hand])
    rgb = np.full_like(xyz, 0.5)
    mask = np.r_[np.zeros(len(cloud), bool), np.ones(len(hand), bool)]
    place = RiEMannModule("conf/model/cpu.yaml").policy.eval()  # untrained: some pose
    place.held_template = held
    plain = place.predict(xyz, rgb)["pose"]
    expected = in_hand(plain, held, cloud, tcp).pose
    assert geodesic_distance(expected, plain) > 0.1
    out = place.predict(xyz, rgb, tcp_pose=tcp, hand_mask=mask)
    np.testing.assert_allclose(out["pose"], expected, atol=1e-9)
    assert out["in_hand"].accepted and out["in_hand"].fitness > 0.5
    assert place.predict(xyz, rgb, refine=False, tcp_pose=tcp)["in_hand"] is None

    observation = SimpleNamespace(xyz=xyz, rgb=rgb, hand_mask=mask, tcp_pose=tcp)
    networks = {"pick": place, "place": place}
    for refine, on, pose in ((None, True, expected), (["pick"], True, plain), (None, False, plain)):
        policy = NetworkPolicy(networks, refine=refine, in_hand=on)
        np.testing.assert_allclose(policy.act("place", observation).pose, pose, atol=1e-9)


def test_a_stage_that_holds_its_object_takes_the_registered_depth(held):
    """The depth along the approach is the network's where the target object itself is
    registered (a pick), the registration's where a place registers its receiver."""

    class Recording:
        def refine_turns(self, xyz, candidates, fallback, keep_depth=True):
            self.keep_depth = keep_depth
            return Refinement(fallback, 1.0, 0.0, 0.0, True)

    policy = RiEMannModule("conf/model/cpu.yaml").policy.eval()
    policy.template = Recording()
    rng = np.random.default_rng(1)
    xyz, rgb = 0.2 * rng.random((600, 3)), rng.random((600, 3))
    policy.predict(xyz, rgb)
    assert policy.template.keep_depth
    policy.held_template = held
    policy.predict(xyz, rgb)
    assert not policy.template.keep_depth


@pytest.mark.parametrize(
    "hand, error",
    [
        ({"tcp_pose": 2 * np.eye(4)}, "tcp_pose must be a rigid 4x4 transform"),
        ({"tcp_pose": np.eye(4), "hand_mask": np.ones(5, bool)}, r"hand_mask must be .* \(600,\)"),
        ({"hand_mask": np.zeros(600, bool)}, "hand_mask without tcp_pose"),
    ],
)
def test_predict_names_a_bad_hand(hand, error):
    policy = RiEMannModule("conf/model/cpu.yaml").policy.eval()
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=error):
        policy.predict(0.2 * rng.random((600, 3)), rng.random((600, 3)), **hand)


def test_a_holding_stage_carries_its_held_template_in_the_checkpoint(tmp_path):
    """The CLI writes the held object's template of place demos into their checkpoint."""
    root = tmp_path / "data"
    folder = demo_dir(root, "mug_on_rack", "place", "T")
    files = [f"episode_{i:06d}.npz" for i in range(3)]
    demos = holding_demos(np.random.default_rng(10))
    for name, demo in zip(files, demos, strict=True):
        write_demo(folder / name, demo)
    module = RiEMannModule("conf/model/cpu.yaml", {"r1": 0.15})
    checkpoint = {
        "state_dict": module.state_dict(),
        "demos": {"task": "mug_on_rack", "stage": "place", "setting": "T", "files": files},
    }
    module.on_save_checkpoint(checkpoint)
    path = tmp_path / "place.ckpt"
    torch.save(checkpoint, path)
    assert main([str(path), "--data", str(root)]) == 0
    expected = held_template(demos, 0.15)
    np.testing.assert_allclose(load_policy(path).held_template.points, expected.points, atol=1e-6)
