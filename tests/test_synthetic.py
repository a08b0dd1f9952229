"""Synthetic demonstrations: the target is fixed to the mug, the mug sits where it is asked."""

from __future__ import annotations

import numpy as np
import pytest

from riemann.assets.mug import TRAIN_MUGS
from riemann.data.synthetic import rim_grasp, synthetic_demo

MUG_HEIGHT_RANGE = (0.02, 0.2)  # metres: anything a mug's points could span


def _mug_points(demo):
    return demo.xyz[demo.xyz[:, 2] > 1e-4]  # the table top is the plane z = 0


@pytest.mark.parametrize("rotation", ["z90", "so3"])
def test_target_is_the_rim_grasp_carried_by_the_mug(rotation):
    demo = synthetic_demo(4, rotation, num_points=512)
    T = np.array(demo.meta["objects"]["mug"]["pose"])
    np.testing.assert_allclose(demo.pose, T @ rim_grasp(TRAIN_MUGS["blue"]), atol=1e-12)
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
    if rotation == "z90":
        assert T[2, 2] == pytest.approx(1.0)
        assert 0 <= np.degrees(np.arctan2(T[1, 0], T[0, 0])) <= 90


@pytest.mark.parametrize("clearance", [0.0, 0.05])
def test_lowest_mug_point_sits_the_clearance_above_the_table(clearance):
    for seed in range(3):
        demo = synthetic_demo(seed, "so3", num_points=1024, clearance=clearance)
        mug = _mug_points(demo)
        assert mug[:, 2].min() == pytest.approx(clearance, abs=0.01)  # a sampled surface
        assert MUG_HEIGHT_RANGE[0] < np.ptp(mug[:, 2]) < MUG_HEIGHT_RANGE[1]
        assert (demo.xyz[:, 2] >= -1e-6).all()
