"""Smoke test of ``python -m riemann.bench --quick`` and of its timing helpers."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from riemann import bench
from riemann.bench import rigid


def test_measure_stops_at_the_budget():
    calls = []
    timing = bench.measure(lambda: calls.append(1), repeats=3, budget=10.0)
    assert timing.runs == 3 and len(calls) == 4  # one warm-up
    assert timing.median >= 0 and timing.cpu >= 0
    slow = bench.measure(lambda: calls.append(1), repeats=3, budget=-1.0)
    assert slow.runs == 1 and "1 run" in slow.text()
    assert bench.Timing(skipped=True).text() == "skipped"
    assert math.isnan(bench.Timing().median)


def test_quick_bench_writes_its_tables(tmp_path):
    path = bench.main(["--quick", "--threads", "1", "--out", str(tmp_path), "--machine", "m"])
    text = path.read_text()
    assert path == tmp_path / "m.md"
    for heading in (
        "## One layer",
        "## One network",
        "## Whole policy",
        "## Where else",
        "## Fused so2 inference kernel",
        "## so2 saliency network",
    ):
        assert heading in text
    assert "FPS 2048 -> 256, open3d" in text
    table = [line for line in text.splitlines() if line.startswith("| 2 | 96 |")]
    assert len(table) == 1 and "skipped" not in table[0]


class _Preprocess:
    crop_center, crop_side = (0.1, -0.2, 0.3), 2.0


class _FixedPose:
    """Answers the identity whatever the scene: not equivariant at all."""

    config = type("Config", (), {"preprocess": _Preprocess})
    template = None

    def predict(self, xyz, rgb, turns=1, refine=True):
        return {"pose": np.eye(4)}


class _FarthestPointsFrame(_FixedPose):
    """Centroid and a frame from the two points farthest from it: exactly equivariant."""

    def predict(self, xyz, rgb, turns=1, refine=True):
        c = xyz.mean(0)
        b, a = xyz[np.argsort(np.linalg.norm(xyz - c, axis=1))[-2:]] - c
        e1 = a / np.linalg.norm(a)
        e2 = b - (b @ e1) * e1
        e2 /= np.linalg.norm(e2)
        pose = np.eye(4)
        pose[:3, :3] = np.stack([e1, e2, np.cross(e1, e2)], axis=1)
        pose[:3, 3] = c
        return {"pose": pose}


def _demos(n):
    from riemann.data.synthetic import synthetic_demo

    return [synthetic_demo(seed=i, num_points=300) for i in range(n)]


def test_rigid_motion_errors_against_hand_computed_values():
    """A fixed answer is off by each motion itself (about the crop's centre); an exactly
    equivariant one has no gap and the same error turned as recorded."""
    demos = _demos(2)
    fixed = rigid.rigid_errors(_FixedPose(), demos, motions=3, seed=5)
    centre = np.array(_Preprocess.crop_center)
    rotations = Rotation.random(6, random_state=5).as_matrix()
    by_hand = [
        np.hypot(Rotation.from_matrix(R).magnitude(), np.linalg.norm(centre - R @ centre))
        for R in rotations
    ]
    np.testing.assert_allclose(fixed.gap.ravel(), by_hand, atol=1e-9)
    exact = rigid.rigid_errors(_FarthestPointsFrame(), demos, motions=3, seed=5)
    assert exact.gap.max() < 1e-6
    np.testing.assert_allclose(exact.turned, exact.recorded[:, None].repeat(3, 1), atol=1e-6)
    assert abs(exact.ratio() - 1) < 1e-6
    assert "| 2 x 3 |" in rigid.report(
        [
            {"task": "t", "stage": "s", "refine": False, "demos": 2, "motions": 3}
            | dict.fromkeys(["recorded_mean", "recorded_median", "turned_mean"], 0.1)
            | dict.fromkeys(["turned_median", "ratio", "gap_mean", "gap_max"], 0.1)
        ],
        "cmd",
    )
