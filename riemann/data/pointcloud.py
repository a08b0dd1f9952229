"""Point-cloud operations shared by the simulator and the policy's pre-processing.

All functions take and return numpy arrays: ``xyz`` (N, 3) float, ``rgb`` (N, 3) in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from riemann.data.sampling import farthest_point_indices as fast_farthest_point_indices
from riemann.data.sampling import spaced_indices


@dataclass(frozen=True)
class PreprocessConfig:
    """What :func:`preprocess_cloud` does to a raw scene before a network sees it, in
    training (the DataModule) and at inference (``RiEMannPolicy.predict``)."""

    crop_center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    crop_side: float | None = 2.0  # cube side in metres; None keeps everything
    voxel_size: float | None = None  # metres; None skips the voxel grid
    spacing: float | None = None  # farthest-point sampling down to it (m); None: all
    max_points: int | None = None  # farthest-point budget; None keeps every point


def in_cube(xyz: np.ndarray, center=(0.0, 0.0, 0.0), side: float = 2.0) -> np.ndarray:
    """Whether each point lies in the axis-aligned cube of side ``side`` around ``center``."""
    return np.all(np.abs(xyz - np.asarray(center, dtype=xyz.dtype)) <= side / 2, axis=1)


def crop_to_cube(
    xyz: np.ndarray, rgb: np.ndarray, center=(0.0, 0.0, 0.0), side: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """Keep the points inside the axis-aligned cube of side ``side`` centred on ``center``."""
    keep = in_cube(xyz, center, side)
    return xyz[keep], rgb[keep]


def voxel_cells(xyz: np.ndarray, voxel_size: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The occupied cells of a cubic voxel grid: (first point of each cell, cell of each
    point, points per cell), cells in a deterministic order."""
    if voxel_size <= 0:
        raise ValueError(f"voxel_size must be positive, got {voxel_size}")
    keys = np.floor(xyz / voxel_size).astype(np.int64)
    _, first, inverse, counts = np.unique(
        keys, axis=0, return_index=True, return_inverse=True, return_counts=True
    )
    return first, inverse.reshape(-1), counts


def voxel_first_indices(xyz: np.ndarray, voxel_size: float) -> np.ndarray:
    """Sorted indices of the first point in each occupied voxel (keeps points exact, as the
    simulator's cameras need to keep each point's actor id)."""
    if len(xyz) == 0:
        return np.arange(0)
    return np.sort(voxel_cells(xyz, voxel_size)[0])


def voxel_downsample(
    xyz: np.ndarray, rgb: np.ndarray, voxel_size: float
) -> tuple[np.ndarray, np.ndarray]:
    """Average the points (and colours, or any (N, C) features) falling in each cubic
    voxel; deterministic order."""
    if voxel_size <= 0:
        raise ValueError(f"voxel_size must be positive, got {voxel_size}")
    if len(xyz) == 0:
        return xyz, rgb
    _, inverse, counts = voxel_cells(xyz, voxel_size)
    out_xyz = np.zeros((len(counts), 3), dtype=np.float64)
    out_rgb = np.zeros((len(counts), rgb.shape[1]), dtype=np.float64)
    np.add.at(out_xyz, inverse, xyz)
    np.add.at(out_rgb, inverse, rgb)
    out_xyz /= counts[:, None]
    out_rgb /= counts[:, None]
    return out_xyz.astype(xyz.dtype), out_rgb.astype(rgb.dtype)


def farthest_point_indices(xyz: np.ndarray, k: int, start: int = 0) -> np.ndarray:
    """Indices of ``k`` points chosen by farthest-point sampling, starting at ``start``.

    The plain numpy reference that :mod:`riemann.data.sampling` (open3d, 10x faster, the
    one the pipeline uses) is tested and benchmarked against. Returns all indices when
    ``k >= len(xyz)``.
    """
    n = len(xyz)
    if k >= n:
        return np.arange(n)
    pts = np.ascontiguousarray(xyz, dtype=np.float32)
    chosen = np.empty(k, dtype=np.int64)
    dist = np.full(n, np.inf, dtype=np.float32)
    idx = start
    for i in range(k):
        chosen[i] = idx
        d = pts - pts[idx]
        np.minimum(dist, np.einsum("ij,ij->i", d, d), out=dist)
        idx = int(dist.argmax())
    return chosen


def central_index(xyz: np.ndarray) -> int:
    """The index of the point nearest the cloud's centroid: a first point for
    farthest-point sampling that moves with the cloud under any rigid motion and does not
    depend on the order of the points (the first point does)."""
    return int(np.argmin(np.sum((xyz - xyz.mean(0)) ** 2, axis=1)))


def sample_indices(
    xyz: np.ndarray, config: PreprocessConfig, rng: np.random.Generator | None = None
) -> np.ndarray:
    """Sorted indices of the points that the spacing and the point budget of ``config``
    keep, in that order. Both sample the farthest points, from :func:`central_index` when
    ``rng`` is None (inference: the sample commutes with rigid motions, the voxel grid on
    world axes does not) and from a random point otherwise (the DataModule: a new sample
    of the same surfaces at every training step)."""
    keep = np.arange(len(xyz))
    if config.spacing is not None and len(xyz):
        start = central_index(xyz) if rng is None else int(rng.integers(len(xyz)))
        keep = spaced_indices(xyz, config.spacing, start)
    if config.max_points is not None and len(keep):
        part = xyz[keep]
        start = central_index(part) if rng is None else int(rng.integers(len(keep)))
        keep = keep[fast_farthest_point_indices(part, config.max_points, start)]
    return keep


def _check_left(name: str, step: str, n: int, given: int, min_points: int) -> None:
    if n < min_points:
        raise ValueError(
            f"{name}: {step} left {n} of the {given} points given; the configuration needs "
            f"at least {min_points}"
        )


def crop_to_workspace(
    xyz: np.ndarray,
    rgb: np.ndarray,
    config: PreprocessConfig,
    min_points: int = 0,
    name: str = "predict",
) -> tuple[np.ndarray, np.ndarray]:
    """The workspace crop of ``config`` (none without ``crop_side``); fewer than
    ``min_points`` left raises ``ValueError`` saying that the crop emptied the cloud."""
    if config.crop_side is None:
        return xyz, rgb
    given = len(xyz)
    xyz, rgb = crop_to_cube(xyz, rgb, config.crop_center, config.crop_side)
    step = f"the workspace crop (a cube of side {config.crop_side} m)"
    _check_left(name, step, len(xyz), given, min_points)
    return xyz, rgb


def preprocess_cloud(
    xyz: np.ndarray,
    rgb: np.ndarray,
    config: PreprocessConfig,
    min_points: int = 0,
    name: str = "predict",
) -> tuple[np.ndarray, np.ndarray]:
    """Crop, voxel grid, spacing and farthest-point budget of ``config``, in that order;
    the same in training (the DataModule) and at inference (``RiEMannPolicy.predict``).
    A step that leaves fewer than ``min_points`` raises ``ValueError`` naming it: a cloud
    emptied by the crop would otherwise read as an empty cloud given."""
    given = len(xyz)
    xyz, rgb = crop_to_workspace(xyz, rgb, config, min_points, name)
    if config.voxel_size is not None:
        xyz, rgb = voxel_downsample(xyz, rgb, config.voxel_size)
        step = f"the {config.voxel_size} m voxel grid"
        _check_left(name, step, len(xyz), given, min_points)
    keep = sample_indices(xyz, config)
    _check_left(name, "the point sampling", len(keep), given, min_points)
    return xyz[keep], rgb[keep]
