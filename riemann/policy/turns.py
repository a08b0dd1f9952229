"""Test-time averaging over turns of the scene: the prediction as the group average.

An SE(3)-equivariant policy would predict the same world pose from a turned scene. Ours
does only up to its discretisation (the voxel grid, farthest-point sampling, the k-nearest
edges and the region of interest are all taken in the turned frame), so predictions from
a few turns of one scene scatter around the exact group average. :func:`agreeing_poses`
keeps the largest group of those that agree (a turn whose heat map picked another peak is
an outlier, not noise) and :func:`mean_pose` averages them.

The turns are fixed (:func:`scene_turns`, seeded), so a prediction is repeatable.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

AGREE_DEG = 20.0  # two predictions agree within this rotation angle ...
AGREE_M = 0.03  # ... and this distance between their positions


def scene_turns(count: int, seed: int = 0) -> np.ndarray:
    """(count, 3, 3): the identity, then ``count - 1`` uniformly random rotations drawn
    from ``seed`` (the same every call)."""
    if count < 1:
        raise ValueError(f"turns must be at least 1 (1: the scene as observed), got {count}")
    rest = Rotation.random(count - 1, random_state=seed).as_matrix() if count > 1 else []
    return np.concatenate([np.eye(3)[None], np.reshape(rest, (-1, 3, 3))])


def agreement(
    a: np.ndarray, b: np.ndarray, angle_deg: float = AGREE_DEG, distance: float = AGREE_M
) -> np.ndarray:
    """(A, B) bool: whether pose ``a[i]`` agrees with ``b[j]`` (poses (A, 4, 4), (B, 4, 4)):
    within ``angle_deg`` of rotation and ``distance`` between their positions."""
    cos = (np.einsum("aij,bij->ab", a[:, :3, :3], b[:, :3, :3]) - 1) / 2  # cos of the angle
    apart = np.linalg.norm(a[:, None, :3, 3] - b[None, :, :3, 3], axis=-1)
    return (cos >= np.cos(np.radians(angle_deg))) & (apart <= distance)


def agreeing_poses(
    poses: np.ndarray, angle_deg: float = AGREE_DEG, distance: float = AGREE_M
) -> np.ndarray:
    """Indices of the largest set of ``poses`` (N, 4, 4) that agree with one of them
    (within ``angle_deg`` and ``distance``); ties go to the first, the scene as observed."""
    near = agreement(poses, poses, angle_deg, distance)
    return np.flatnonzero(near[int(np.argmax(near.sum(1)))])


def mean_pose(poses: np.ndarray) -> np.ndarray:
    """The chordal mean rotation and the mean position of ``poses`` (N, 4, 4)."""
    out = np.eye(4)
    out[:3, :3] = Rotation.from_matrix(poses[:, :3, :3]).mean().as_matrix()
    out[:3, 3] = poses[:, :3, 3].mean(0)
    return out


def turn(xyz: np.ndarray, rotation: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """``xyz`` turned by ``rotation`` about ``centre``; the identity returns it untouched."""
    if np.array_equal(rotation, np.eye(3)):
        return xyz
    return (xyz - centre) @ rotation.T + centre


def average_turns(
    rotations: np.ndarray,
    centre: np.ndarray,
    pose: np.ndarray,
    saliency_point: np.ndarray,
    direction: np.ndarray | None = None,
) -> dict[str, np.ndarray | None]:
    """One prediction from those of the scene turned by each of ``rotations`` (K, 3, 3)
    about ``centre``: ``pose`` (K, 4, 4), ``saliency_point`` (K, 3) and ``direction``
    (K, 3) are turned back to the world and averaged over :func:`agreeing_poses`; the
    turns' own poses, in the world, are ``turn_poses`` (K, 4, 4). A single turn (the
    identity) is returned as predicted."""
    if len(rotations) == 1:
        return {
            "pose": pose[0],
            "direction": None if direction is None else direction[0],
            "saliency_point": saliency_point[0],
            "turn_poses": pose,
        }
    back = rotations.transpose(0, 2, 1)
    shift = centre - back @ centre
    poses = np.tile(np.eye(4), (len(rotations), 1, 1))
    poses[:, :3, :3] = back @ pose[:, :3, :3]
    poses[:, :3, 3] = np.einsum("kij,kj->ki", back, pose[:, :3, 3]) + shift
    points = np.einsum("kij,kj->ki", back, saliency_point) + shift
    keep = agreeing_poses(poses)
    out = {"pose": mean_pose(poses[keep]), "direction": None, "turn_poses": poses}
    out["saliency_point"] = points[keep].mean(0)
    if direction is not None:
        mean = np.einsum("kij,kj->ki", back, direction)[keep].mean(0)
        out["direction"] = mean / np.linalg.norm(mean)
    return out
