"""The fast farthest-point samplers pick the same points as the reference numpy loop and
open3d's sampler, and the spaced sampler the same as a budget that stops where it does,
compiled or not."""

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


# (0.1: fewer points than a third of the cloud, so open3d's head shrinks before the loop)
@pytest.mark.parametrize(("spacing", "start"), [(0.03, 0), (0.03, 1234), (0.1, 5)])
def test_a_spaced_sample_is_the_farthest_point_sample_that_reaches_its_spacing(spacing, start):
    xyz = np.random.default_rng(1).uniform(0, 0.3, size=(3000, 3))
    kept = sampling.spaced_indices(xyz, spacing, start)
    assert start in kept and 10 < len(kept) < 1500
    assert np.array_equal(kept, sampling.farthest_point_indices(xyz, len(kept), start))

    def farthest_from(picked):
        return np.linalg.norm(xyz[:, None] - xyz[None, picked], axis=-1).min(axis=1).max()

    pairwise = np.linalg.norm(xyz[kept, None] - xyz[None, kept], axis=-1)
    assert pairwise[~np.eye(len(kept), dtype=bool)].min() >= spacing
    assert farthest_from(kept) < spacing
    # one point fewer, and the spacing is not reached
    assert farthest_from(sampling.farthest_point_indices(xyz, len(kept) - 1, start)) >= spacing


def test_a_spaced_sample_keeps_the_same_points_under_a_rigid_motion():
    rng = np.random.default_rng(3)
    xyz = rng.uniform(-0.2, 0.2, size=(2000, 3))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    moved = xyz @ q.T + rng.normal(size=3)
    assert np.array_equal(
        sampling.spaced_indices(xyz, 0.02, 7), sampling.spaced_indices(moved, 0.02, 7)
    )


def test_a_spaced_sample_rejects_a_bad_spacing_or_start():
    with pytest.raises(ValueError, match="spacing must be positive"):
        sampling.spaced_indices(np.zeros((4, 3)), 0.0)
    with pytest.raises(ValueError, match="start must index one of the 4 points"):
        sampling.spaced_indices(np.zeros((4, 3)), 0.01, start=4)


def _voxel_scene(seed: int) -> np.ndarray:
    """A table with a mug-sized cylinder on it, on a 1 cm voxel grid (cell centroids of a
    dense random sample), as the pipeline's clouds are before the spacing."""
    rng = np.random.default_rng(seed)
    table = np.c_[rng.uniform(-0.3, 0.3, (40000, 2)), np.zeros(40000)]
    angle, height = rng.uniform(0, 2 * np.pi, 20000), rng.uniform(0, 0.1, 20000)
    mug = np.c_[0.04 * np.cos(angle), 0.04 * np.sin(angle), height]
    xyz = np.concatenate([table, mug]) + rng.normal(0, 1e-3, (60000, 3))
    return pointcloud.voxel_downsample(xyz, np.zeros_like(xyz), 0.01)[0]


def _clouds_and_starts(seed: int, points: int):
    """A voxelised scene and a uniform cloud of ``points``, each with a random start."""
    assert sampling._extension() is not None, "no C++ toolchain to build it"
    rng = np.random.default_rng(seed)
    for xyz in (_voxel_scene(seed), rng.uniform(0, 0.3, size=(points, 3))):
        yield xyz, int(np.random.default_rng(seed).integers(len(xyz)))


@pytest.mark.parametrize(("seed", "k"), [(0, 4096), (1, 500), (2, 2)])
def test_the_compiled_sampler_keeps_open3ds_points_at_a_count(seed, k):
    for xyz, start in _clouds_and_starts(seed, 6000):
        fast = sampling.farthest_point_indices(xyz, k, start)
        assert len(fast) == k and start in fast
        assert np.array_equal(fast, sampling.farthest_point_indices_open3d(xyz, k, start))


@pytest.mark.parametrize(("seed", "spacing"), [(0, 0.0172), (1, 0.012), (2, 0.03), (3, 0.1)])
def test_the_compiled_spaced_sampler_keeps_the_numpy_samplers_points(seed, spacing):
    for xyz, start in _clouds_and_starts(seed, 3000):
        fast = sampling.spaced_indices(xyz, spacing, start)
        assert len(fast) > 5 and start in fast
        assert np.array_equal(fast, sampling.spaced_indices_numpy(xyz, spacing, start))


def test_a_sampler_that_cannot_be_built_leaves_open3d_and_numpy(monkeypatch):
    from torch.utils import cpp_extension

    def fail(**kwargs):
        raise RuntimeError("no compiler here")

    xyz = np.random.default_rng(5).uniform(0, 0.3, size=(2000, 3))
    spaced = sampling.spaced_indices(xyz, 0.03, 11)
    counted = sampling.farthest_point_indices(xyz, 99, 4)
    monkeypatch.setattr(cpp_extension, "load", fail)
    sampling._extension.cache_clear()
    try:
        with pytest.warns(UserWarning, match="no compiler here"):
            assert np.array_equal(sampling.spaced_indices(xyz, 0.03, 11), spaced)
        assert np.array_equal(sampling.farthest_point_indices(xyz, 99, 4), counted)
    finally:
        sampling._extension.cache_clear()
        monkeypatch.undo()
    assert sampling._extension() is not None
