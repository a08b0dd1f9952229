"""The pipeline's point samplers.

Farthest-point sampling, stopped at a count (:func:`farthest_point_indices`) or at a
spacing (:func:`spaced_indices`), runs in C++ (``csrc/farthest.cpp``: each pick visits only
the points it can bring closer, through a grid, so a sample costs about O(n log n) instead
of the O(n k) of updating every point at every pick). Where that cannot be built, open3d's
C++ loop takes counts and a numpy loop spacings. All pick the same points, those of
:func:`riemann.data.pointcloud.farthest_point_indices` computed in float64 (same start,
same greedy rule, ties to the lower index), returned in increasing index order, not in
selection order, which no consumer of a point cloud depends on
(``python -m riemann.bench``, ``results/bench/``).

A spaced sample stops at a distance, not at a count: a count spreads over the whole
scene's area, so the density it leaves on an object depends on what else is in the scene.
"""

from __future__ import annotations

import itertools
from functools import cache
from pathlib import Path
from types import ModuleType

import numpy as np
import open3d as o3d
import torch
from scipy.spatial import cKDTree

from riemann import native


def farthest_point_indices(xyz: np.ndarray, k: int, start: int = 0) -> np.ndarray:
    """Sorted indices (k,) of ``k`` farthest-point samples of ``xyz`` (N, 3), from ``start``.

    Returns all indices when ``k >= len(xyz)``.
    """
    n = len(xyz)
    if k >= n:
        return np.arange(n)
    if not 0 <= start < n:
        raise ValueError(f"start must index one of the {n} points, got {start}")
    module = _extension()
    if module is None:
        return farthest_point_indices_open3d(xyz, k, start)
    return module.farthest_indices(_points(xyz), 0.0, int(k), int(start)).numpy()


def farthest_point_indices_open3d(xyz: np.ndarray, k: int, start: int = 0) -> np.ndarray:
    """:func:`farthest_point_indices` without the C++ extension, through open3d's sampler
    (``0 <= start < len(xyz)``, ``k < len(xyz)``)."""
    n = len(xyz)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(xyz, np.float64)))
    # open3d keeps per-point attributes through the sampling: carry each point's index.
    tags = np.zeros((n, 3))
    tags[:, 0] = np.arange(n)
    cloud.normals = o3d.utility.Vector3dVector(tags)
    picked = cloud.farthest_point_down_sample(k, start)
    return np.sort(np.asarray(picked.normals)[:, 0].astype(np.int64))


def farthest_point_sample(
    xyz: np.ndarray, rgb: np.ndarray, k: int, start: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Down-sample to ``k`` points by farthest-point sampling (all points if fewer)."""
    idx = farthest_point_indices(xyz, k, start)
    return xyz[idx], rgb[idx]


@cache
def _extension() -> ModuleType | None:
    return native.load(
        "riemann_farthest",
        Path(__file__).with_name("csrc") / "farthest.cpp",
        "the farthest-point sampler",
        "farthest-point samples use open3d and numpy",
        ("-ffp-contract=off",),  # the squared distances of numpy and open3d, to the last bit
        headers=("grid.h",),
    )


def _points(xyz: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(xyz, dtype=np.float64))


def spaced_indices(xyz: np.ndarray, spacing: float, start: int = 0) -> np.ndarray:
    """Sorted indices of a farthest-point sample of ``xyz`` (N, 3) from ``start`` that stops
    once every point lies within ``spacing`` of a kept one, instead of at a count.

    No two kept points are closer than ``spacing``, and an object keeps the same density
    whatever else is in the cloud. Where a budget stopped at that spacing it keeps the same
    points. It depends on distances alone, so a rigid motion keeps the same indices.
    Where the C++ sampler cannot be built, :func:`spaced_indices_numpy` takes it.
    """
    if spacing <= 0:
        raise ValueError(f"spacing must be positive, got {spacing}")
    n = len(xyz)
    if not 0 <= start < n:
        raise ValueError(f"start must index one of the {n} points, got {start}")
    module = _extension()
    if module is None:
        return spaced_indices_numpy(xyz, spacing, start)
    return module.farthest_indices(_points(xyz), float(spacing), -1, int(start)).numpy()


def spaced_indices_numpy(xyz: np.ndarray, spacing: float, start: int = 0) -> np.ndarray:
    """:func:`spaced_indices` without the C++ extension. open3d's sampler stops at a count
    only: it picks the sample's head (a third of the points, or a third of that while the
    head reaches the spacing), and a numpy loop goes on from there, dropping the points
    already within ``spacing``, which can be neither picked nor matter."""
    pts = np.asarray(xyz, dtype=np.float64)
    n = len(pts)
    limit = spacing**2
    size = max(n // 3, 1)
    while True:  # a head short of the spacing; a third as long while it goes past it
        head = farthest_point_indices_open3d(pts, size, start)
        nearest = cKDTree(pts[head]).query(pts)[0] ** 2  # to the kept points
        if size == 1 or nearest.max() >= limit:
            break
        size = max(size // 3, 1)
    kept, live = [head], np.flatnonzero(nearest >= limit)
    pts, nearest = pts[live], nearest[live]
    for step in itertools.count(1):
        if not len(live):
            break
        at = int(nearest.argmax())
        if nearest[at] < limit:
            break
        kept.append(live[at : at + 1])
        d = pts - pts[at]
        np.minimum(nearest, np.einsum("ij,ij->i", d, d), out=nearest)
        if step % 32 == 0:
            far = nearest >= limit
            live, pts, nearest = live[far], pts[far], nearest[far]
    return np.sort(np.concatenate(kept))
