"""Synthetic demonstrations: a procedural mug as points on a table, a handle grasp target.

For tests and smoke runs without the simulator. The mug comes from
:mod:`riemann.assets` (the same meshes the simulator builds). The target grasps the rim
straight above the handle, from above, fingers closing across the wall: fixed in the
mug's frame, so it moves exactly with the mug, and determined by local geometry (the rim
says where up is, the wall's curvature and the handle below say which way is out), which
is what a policy with small receptive fields can learn. Two pose distributions:

* ``"z90"``: upright on the table, rotated about z by up to 90 degrees (setting T),
* ``"so3"``: an arbitrary 3D rotation, lowered until it rests on the table (setting NP),
  or held ``clearance`` above it: a mug resting on its rim has the rim grasp inside the
  table, and the table's points right at the rim change the very geometry the target is
  defined by, which no rigid motion of the training scenes contains.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from riemann.assets.mug import TRAIN_MUGS, MugParams, mug_surface
from riemann.data.demo import Demo, demo_filename, write_demo
from riemann.data.sampling import farthest_point_sample

TASK, STAGE = "synthetic_mug", "grasp_rim"
SETTINGS = {"z90": "T", "so3": "NP"}
TABLE_COLOR = (0.55, 0.5, 0.45)


def rim_grasp(mug: MugParams, depth: float = 0.015) -> np.ndarray:
    """Grasp pose in the mug frame (4x4): mid-wall on the rim above the handle (+x side),
    ``depth`` below the top, approaching straight down, fingers closing along x."""
    z = mug.height - depth
    T = np.eye(4)
    # columns: x = y cross z (mug +y), y = closing axis (mug +x), z = approach (down).
    T[:3, :3] = np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]])
    T[:3, 3] = [mug.radius_at(z) - mug.wall / 2, 0.0, z]
    return T


def object_pose(
    rng: np.random.Generator, rotation: str, mug_points: np.ndarray, clearance: float = 0.0
) -> np.ndarray:
    """Mug pose in the world: random placement near the table centre, its lowest point
    ``clearance`` above the table top (z = 0)."""
    if rotation == "z90":
        R = Rotation.from_euler("z", rng.uniform(0, np.pi / 2)).as_matrix()
    elif rotation == "so3":
        R = Rotation.random(random_state=rng).as_matrix()
    else:
        raise ValueError(f"rotation must be one of {sorted(SETTINGS)}, got {rotation!r}")
    T = np.eye(4)
    T[:3, :3] = R
    T[:2, 3] = rng.uniform(-0.04, 0.04, size=2)
    T[2, 3] = clearance - (mug_points @ R.T)[:, 2].min()
    return T


def synthetic_demo(
    seed: int,
    rotation: str = "z90",
    mug: MugParams = TRAIN_MUGS["blue"],
    num_points: int = 2048,
    table_half_size: float = 0.12,
    clearance: float = 0.0,
) -> Demo:
    """One scene: ``num_points`` farthest-point samples of the mug and the table top (twice
    the CPU preset's budget, so that training can draw a new sample of it every step)."""
    rng = np.random.default_rng(seed)
    mug_xyz, mug_rgb = mug_surface(mug, n=3 * num_points, seed=seed)
    T = object_pose(rng, rotation, mug_xyz, clearance)
    mug_xyz = mug_xyz @ T[:3, :3].T + T[:3, 3]
    table_xyz = np.zeros((3 * num_points, 3))
    table_xyz[:, :2] = rng.uniform(-table_half_size, table_half_size, size=(3 * num_points, 2))
    table_rgb = np.clip(TABLE_COLOR + rng.normal(0, 0.03, size=table_xyz.shape), 0, 1)
    xyz = np.concatenate([mug_xyz, table_xyz]).astype(np.float32)
    rgb = np.concatenate([mug_rgb, table_rgb]).astype(np.float32)
    xyz, rgb = farthest_point_sample(xyz, rgb, num_points, start=int(rng.integers(len(xyz))))
    meta = {
        "task": TASK,
        "stage": STAGE,
        "setting": SETTINGS[rotation],
        "seed": seed,
        "objects": {"mug": {"instance": mug.name, "pose": T.tolist()}},
    }
    return Demo(xyz=xyz, rgb=rgb, pose=T @ rim_grasp(mug), meta=meta)


def write_synthetic_demos(
    out_dir: str | Path,
    seeds: Iterable[int],
    rotation: str = "z90",
    num_points: int = 2048,
    clearance: float = 0.0,
) -> list[Path]:
    """Write one demo file per seed into ``out_dir`` (skipping files already there)."""
    out_dir = Path(out_dir)
    paths = []
    for seed in tqdm(list(seeds), desc=f"synthetic demos ({rotation})", leave=False):
        path = out_dir / demo_filename(seed)
        if not path.exists():
            demo = synthetic_demo(seed, rotation, num_points=num_points, clearance=clearance)
            write_demo(path, demo)
        paths.append(path)
    return paths
