"""Farthest-point sampling through open3d's C++ loop, about 10x faster than a numpy loop
(``python -m riemann.bench``, ``results/bench/``). The selected set is the
one of :func:`riemann.data.pointcloud.farthest_point_indices` computed in float64 (same
start, same greedy rule); it comes back in increasing index order, not in selection
order, which no consumer of a point cloud depends on.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d


def farthest_point_indices(xyz: np.ndarray, k: int, start: int = 0) -> np.ndarray:
    """Sorted indices (k,) of ``k`` farthest-point samples of ``xyz`` (N, 3), from ``start``.

    Returns all indices when ``k >= len(xyz)``.
    """
    n = len(xyz)
    if k >= n:
        return np.arange(n)
    if not 0 <= start < n:
        raise ValueError(f"start must index one of the {n} points, got {start}")
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(xyz, np.float64)))
    # open3d keeps per-point attributes through the sampling: carry each point's index.
    tags = np.zeros((n, 3))
    tags[:, 0] = np.arange(n)
    cloud.normals = o3d.utility.Vector3dVector(tags)
    picked = cloud.farthest_point_down_sample(k, start)
    return np.asarray(picked.normals)[:, 0].astype(np.int64)


def farthest_point_sample(
    xyz: np.ndarray, rgb: np.ndarray, k: int, start: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Down-sample to ``k`` points by farthest-point sampling (all points if fewer)."""
    idx = farthest_point_indices(xyz, k, start)
    return xyz[idx], rgb[idx]
