"""Test-time averaging over turns of the scene: the turns, the agreeing set, the means."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from riemann.policy.turns import agreeing_poses, average_turns, mean_pose, scene_turns


def pose(rotvec_deg, t) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_rotvec(np.radians(rotvec_deg)).as_matrix()
    out[:3, 3] = t
    return out


def test_scene_turns_start_with_the_scene_and_repeat():
    R = scene_turns(5)
    assert R.shape == (5, 3, 3) and np.array_equal(R[0], np.eye(3))
    np.testing.assert_allclose(
        R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(R), 1.0)
    assert np.array_equal(R, scene_turns(5)) and np.array_equal(scene_turns(1), np.eye(3)[None])
    with pytest.raises(ValueError, match="turns must be at least 1"):
        scene_turns(0)


def test_agreeing_poses_are_the_largest_group_and_ties_go_to_the_first():
    poses = np.stack(
        [
            pose([0, 0, 170], [0.5, 0, 0]),  # a flipped outlier
            pose([5, 0, 0], [0.0, 0, 0]),
            pose([0, 8, 0], [0.01, 0, 0]),
            pose([0, 0, -6], [0.0, 0.02, 0]),
            pose([0, 0, 0], [0.2, 0, 0]),  # right rotation, 20 cm off
        ]
    )
    assert agreeing_poses(poses).tolist() == [1, 2, 3]
    # The bounds: 25 degrees apart is out; 15 degrees and 2.9 cm apart is in.
    assert agreeing_poses(
        np.stack([pose([0, 0, 0], [0, 0, 0]), pose([25, 0, 0], [0, 0, 0])])
    ).tolist() == [0]
    assert agreeing_poses(
        np.stack([pose([0, 0, 0], [0, 0, 0]), pose([0, 0, 15], [0, 0, 0.029])])
    ).tolist() == [0, 1]


def test_mean_pose_of_symmetric_poses_is_their_middle():
    poses = np.stack([pose([0, 0, 10], [0.1, 0, 0]), pose([0, 0, -10], [0.3, 0.2, 0])])
    np.testing.assert_allclose(mean_pose(poses), pose([0, 0, 0], [0.2, 0.1, 0]), atol=1e-12)


def test_average_turns_turns_back_and_drops_the_outlier():
    """Predictions of an exactly equivariant predictor on turned scenes, one of them
    replaced by a flip: the average is the scene's own prediction."""
    truth, point, direction = (
        pose([20, -30, 40], [0.3, 0.1, 0.2]),
        np.array([0.3, 0.1, 0.25]),
        np.array([0.0, 0.6, 0.8]),
    )
    R, c = scene_turns(6), np.array([0.2, -0.1, 0.05])
    M = np.tile(np.eye(4), (6, 1, 1))
    M[:, :3, :3], M[:, :3, 3] = R, c - R @ c  # turned scene <- world
    poses = M @ truth
    poses[3] = pose([0, 0, 180], [0, 0, 0]) @ poses[3]
    out = average_turns(
        R, c, poses, np.einsum("kij,j->ki", R, point - c) + c, np.einsum("kij,j->ki", R, direction)
    )
    np.testing.assert_allclose(out["pose"], truth, atol=1e-12)
    np.testing.assert_allclose(out["saliency_point"], point, atol=1e-12)
    np.testing.assert_allclose(out["direction"], direction, atol=1e-12)


def test_a_single_turn_is_returned_as_predicted():
    p = pose([1, 2, 3], [0.1, 0.2, 0.3])
    out = average_turns(scene_turns(1), np.zeros(3), p[None], np.ones((1, 3)), None)
    assert np.array_equal(out["pose"], p) and out["direction"] is None
