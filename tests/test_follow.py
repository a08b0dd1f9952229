"""Following a moving object in the simulator (riemann.follow): the path, and a short run."""

from __future__ import annotations

import numpy as np

from riemann.follow import follow, path_pose
from riemann.geometry import random_pose


def test_the_path_turns_about_the_vertical_and_closes():
    start = random_pose(1, generator=None)[0].double().numpy()
    end = path_pose(start, 40, 40, 0.08, 60.0)
    assert np.allclose(end, start)
    mid = path_pose(start, 10, 40, 0.08, 60.0)  # a quarter: the largest turn
    turn = mid[:3, :3] @ start[:3, :3].T
    assert np.isclose(np.degrees(np.arccos(turn[0, 0])), 60.0) and np.allclose(turn[2], [0, 0, 1])
    assert np.isclose(mid[2, 3], start[2, 3]), "it stays on the table"


def test_the_policy_follows_for_a_few_frames():
    result = follow("results/checkpoints/mug_on_rack/pick.ckpt", frames=3)
    records = result["records"]
    assert len(records) == 3 and all(np.isfinite(r["geodesic"]) for r in records)
    expert = np.array([r["expert_xyz"] for r in records])
    assert np.linalg.norm(expert[1] - expert[0]) > 0.01, "the expert's target moves with the mug"
    assert result["fps_policy"] > 0 and result["observe_s_median"] > 0
