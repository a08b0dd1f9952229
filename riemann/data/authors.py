"""The authors' demonstration format (HeegerGao/RiEMann) to ours and back.

Theirs is one ``.npz`` per task stage: ``xyz`` (trajectories, frames, N, 3) and ``rgb`` (the
same, in [0, 1]) scene clouds in metres, ``seg_center`` (trajectories, frames, 3) the target
position, and ``axes`` (trajectories, frames, 9) the target rotation as three unit vectors
v1, v2, v3 in a row. Their training code (``scripts/training/train_mani.py``) reshapes
``axes`` to (3, 3) and transposes it, so v1, v2, v3 are the rotation's **columns**: the
target frame's x, y and z axes. Every frame is its own sample with its own target (their
``utils/data_utils.py`` flattens trajectories x frames), so each becomes one of our demo
files, its trajectory and frame kept in ``meta``. Which of their axes is the gripper's
approach axis their code does not say; ours is column 2 (z), so a recording made with
another convention needs its rotation re-expressed before training. They store no
direction target for articulated tasks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from riemann.data.demo import Demo, validate_demo

KEYS = ("xyz", "rgb", "seg_center", "axes")


def read_authors(path: str | Path, task: str, stage: str) -> list[Demo]:
    """Our demos (one per trajectory and frame) from one of their ``demo.npz`` files."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    with np.load(path, allow_pickle=False) as data:
        missing = [k for k in KEYS if k not in data]
        if missing:
            raise ValueError(f"{path}: missing {missing}; the authors' format has {list(KEYS)}")
        xyz, rgb, centre, axes = (np.asarray(data[k]) for k in KEYS)
    if xyz.ndim != 4 or xyz.shape[-1] != 3:
        raise ValueError(f"{path}: xyz must be (trajectories, frames, N, 3), got {xyz.shape}")
    lead = xyz.shape[:2]
    for key, arr, tail in (
        ("rgb", rgb, xyz.shape[2:]),
        ("seg_center", centre, (3,)),
        ("axes", axes, (9,)),
    ):
        if arr.shape != (*lead, *tail):
            raise ValueError(f"{path}: {key} must be {(*lead, *tail)}, got {arr.shape}")
    demos = []
    for i, j in np.ndindex(*lead):
        pose = np.eye(4)
        pose[:3, :3] = axes[i, j].reshape(3, 3).T  # rows v1, v2, v3 -> columns
        pose[:3, 3] = centre[i, j]
        meta = {"task": task, "stage": stage, "source": str(path), "trajectory": i, "frame": j}
        demo = Demo(xyz[i, j].astype(np.float32), rgb[i, j].astype(np.float32), pose, None, meta)
        demos.append(validate_demo(demo, f"{path}: trajectory {i}, frame {j}"))
    return demos


def write_authors(path: str | Path, demos: list[Demo]) -> Path:
    """Their ``demo.npz`` from our demos that carry ``trajectory`` and ``frame`` in ``meta``
    (every frame of every trajectory, clouds of one size, as their format needs)."""
    from riemann.files import atomic_write

    index = {(d.meta["trajectory"], d.meta["frame"]): d for d in demos}
    trajectories = 1 + max(i for i, _ in index)
    frames = 1 + max(j for _, j in index)
    if len(index) != trajectories * frames or len({len(d.xyz) for d in demos}) != 1:
        raise ValueError("the authors' format needs every (trajectory, frame) and one cloud size")
    grid = [[index[(i, j)] for j in range(frames)] for i in range(trajectories)]
    arrays = {
        "xyz": np.array([[d.xyz for d in row] for row in grid]),
        "rgb": np.array([[d.rgb for d in row] for row in grid]),
        "seg_center": np.array([[d.pose[:3, 3] for d in row] for row in grid]),
        "axes": np.array([[d.pose[:3, :3].T.reshape(9) for d in row] for row in grid]),
    }
    with atomic_write(Path(path), binary=True) as f:
        np.savez(f, **arrays)
    return Path(path)
