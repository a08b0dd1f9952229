"""The fast farthest-point sampler picks the same points as the reference numpy loop."""

from __future__ import annotations

import numpy as np
import pytest

from riemann.data import pointcloud, sampling


@pytest.mark.parametrize(("n", "k", "start"), [(500, 64, 0), (2000, 300, 17), (50, 50, 3)])
def test_fast_fps_selects_the_reference_set(n, k, start):
    xyz = np.random.default_rng(n).uniform(-1, 1, size=(n, 3))
    fast = sampling.farthest_point_indices(xyz, k, start)
    ref = pointcloud.farthest_point_indices(xyz, k, start)
    assert np.array_equal(fast, np.sort(ref))
    assert start in fast


def test_fast_fps_keeps_everything_when_asked_for_more():
    xyz = np.zeros((5, 3))
    assert np.array_equal(sampling.farthest_point_indices(xyz, 9), np.arange(5))


def test_fast_fps_sample_keeps_colours_with_points():
    rng = np.random.default_rng(0)
    xyz, rgb = rng.uniform(size=(300, 3)), rng.uniform(size=(300, 3))
    sx, sc = sampling.farthest_point_sample(xyz, rgb, 40)
    rows = [np.flatnonzero((xyz == p).all(1))[0] for p in sx]
    assert np.array_equal(rgb[rows], sc)


def test_fast_fps_rejects_a_bad_start():
    with pytest.raises(ValueError, match="start must index"):
        sampling.farthest_point_indices(np.zeros((10, 3)), 3, start=10)
