"""The demonstration format: one plain ``.npz`` per sample, readable without this package.

A file holds

* ``xyz``: (N, 3) float32, the scene cloud in the world frame (metres),
* ``rgb``: (N, 3) float32 colours in [0, 1],
* ``pose``: (4, 4) float64, the target end-effector pose (see :mod:`riemann.geometry`
  for the gripper-axis convention),
* ``direction``: (3,) float64 unit vector, only for articulated tasks,
* ``target_mask``: (N,) bool, optional, the points on the target object (the simulator's
  segmentation; ``riemann.demos`` writes it, for the target-colour augmentation),
* ``hand_mask``: (N,) bool, optional, the points on the robot's own hand, and
  ``tcp_pose``: (4, 4) float64, optional, the hand's pose when the scene was observed (the
  robot knows both; a stage that starts with an object in the hand, ``meta["holds"]``,
  learns from them how the demonstrations held it, :mod:`riemann.policy.registration`),
* ``meta``: a 0-d string array holding JSON (task, stage, setting, seed, objects, ...).

Files live under ``<root>/<task>/<stage>/<setting>/`` and are written atomically.
:func:`read_demo` validates every field and names the file and the field when one is wrong.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from riemann.files import atomic_write
from riemann.geometry import rigid_transform_error

REQUIRED_KEYS = ("xyz", "rgb", "pose", "meta")
OPTIONAL_KEYS = ("direction", "target_mask", "hand_mask", "tcp_pose")


class DemoFormatError(ValueError):
    """A demonstration file or array breaks the format; the message names file and field."""


@dataclass
class Demo:
    """One demonstration sample: a scene cloud and the target the expert chose for it."""

    xyz: np.ndarray
    rgb: np.ndarray
    pose: np.ndarray
    direction: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    target_mask: np.ndarray | None = None
    hand_mask: np.ndarray | None = None
    tcp_pose: np.ndarray | None = None

    def without_hand(self) -> np.ndarray:
        """(M, 3): the scene's points that are not the hand's (all of them without a
        ``hand_mask``)."""
        return self.xyz if self.hand_mask is None else self.xyz[~self.hand_mask]


def validate_demo(demo: Demo, source: str = "demo", min_points: int = 1) -> Demo:
    """Check every field of ``demo`` and return it with canonical dtypes.

    Raises :class:`DemoFormatError` naming ``source`` and the field that is wrong.
    """

    def fail(name: str, why: str) -> DemoFormatError:
        return DemoFormatError(f"{source}: {name} {why}")

    xyz, rgb = np.asarray(demo.xyz), np.asarray(demo.rgb)
    for name, arr in (("xyz", xyz), ("rgb", rgb)):
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise fail(name, f"must have shape (N, 3), got {arr.shape}")
        if not np.issubdtype(arr.dtype, np.floating):
            raise fail(name, f"must be a float array, got dtype {arr.dtype}")
        if not np.all(np.isfinite(arr)):
            raise fail(name, "contains NaN or infinite values")
    if len(xyz) < min_points:
        raise fail("xyz", f"has {len(xyz)} points, at least {min_points} needed")
    if len(rgb) != len(xyz):
        raise fail("rgb", f"has {len(rgb)} rows but xyz has {len(xyz)}")
    if rgb.size and (rgb.min() < 0 or rgb.max() > 1):
        raise fail("rgb", f"must lie in [0, 1], got range [{rgb.min():.3g}, {rgb.max():.3g}]")
    pose = _rigid(demo.pose, "pose", fail)
    tcp = None if demo.tcp_pose is None else _rigid(demo.tcp_pose, "tcp_pose", fail)
    direction = None
    if demo.direction is not None:
        direction = np.asarray(demo.direction, dtype=np.float64)
        if direction.shape != (3,) or not np.all(np.isfinite(direction)):
            raise fail("direction", f"must be a finite (3,) vector, got shape {direction.shape}")
        norm = float(np.linalg.norm(direction))
        if abs(norm - 1) > 1e-3:
            raise fail("direction", f"must be a unit vector, got norm {norm:.4f}")
    if not isinstance(demo.meta, dict):
        raise fail("meta", f"must be a dict, got {type(demo.meta).__name__}")
    masks = {}
    for name in ("target_mask", "hand_mask"):
        mask = getattr(demo, name)
        if mask is not None:
            mask = np.asarray(mask)
            if (why := mask_error(mask, len(xyz))) is not None:
                raise fail(name, why)
        masks[name] = mask
    return Demo(
        xyz.astype(np.float32),
        rgb.astype(np.float32),
        pose,
        direction,
        dict(demo.meta),
        tcp_pose=tcp,
        **masks,
    )


def mask_error(mask: np.ndarray, n: int) -> str | None:
    """Why ``mask`` is not a per-point selection of ``n`` points, or None when it is one."""
    if mask.dtype != bool or mask.shape != (n,):
        return f"must be a bool array of shape ({n},), got {mask.dtype} {mask.shape}"
    return None


def _rigid(value: Any, name: str, fail: Callable[[str, str], Exception]) -> np.ndarray:
    pose = np.asarray(value, dtype=np.float64)
    why = rigid_transform_error(pose)
    if why is not None:
        raise fail(name, f"must be a rigid 4x4 transform: {why}")
    return pose


def write_demo(path: str | os.PathLike, demo: Demo) -> Path:
    """Validate and write ``demo`` to ``path`` atomically (temporary file, then rename)."""
    path = Path(path)
    demo = validate_demo(demo, source=str(path))
    arrays: dict[str, np.ndarray] = {
        "xyz": demo.xyz,
        "rgb": demo.rgb,
        "pose": demo.pose,
        "meta": np.array(json.dumps(demo.meta, sort_keys=True)),
    }
    for name in OPTIONAL_KEYS:
        if getattr(demo, name) is not None:
            arrays[name] = getattr(demo, name)
    with atomic_write(path, binary=True) as f:
        np.savez_compressed(f, **arrays)
    return path


def read_demo(path: str | os.PathLike, min_points: int = 1) -> Demo:
    """Read and validate one demonstration file."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:  # truncated: BadZipFile
        raise DemoFormatError(f"{path}: not a readable .npz file ({e})") from e
    for key in REQUIRED_KEYS:
        if key not in data:
            raise DemoFormatError(f"{path}: missing key '{key}' (has {sorted(data)})")
    meta_raw = data["meta"]
    if meta_raw.dtype.kind != "U" or meta_raw.shape != ():
        raise DemoFormatError(
            f"{path}: meta must be a 0-d string array of JSON, "
            f"got {meta_raw.dtype} {meta_raw.shape}"
        )
    try:
        meta = json.loads(str(meta_raw))
    except json.JSONDecodeError as e:
        raise DemoFormatError(f"{path}: meta is not valid JSON ({e})") from e
    demo = Demo(
        data["xyz"], data["rgb"], data["pose"], meta=meta, **{k: data.get(k) for k in OPTIONAL_KEYS}
    )
    return validate_demo(demo, source=str(path), min_points=min_points)


def demo_dir(root: str | os.PathLike, task: str, stage: str, setting: str) -> Path:
    """Folder of one task's stage in one setting: ``<root>/<task>/<stage>/<setting>``."""
    return Path(root) / task / stage / setting


def demo_filename(seed: int) -> str:
    """File name of the episode with the given seed (sorts in seed order)."""
    return f"episode_{seed:06d}.npz"


def list_demos(directory: str | os.PathLike) -> list[Path]:
    """The demonstration files in ``directory``, sorted; a clear error if there are none."""
    directory = Path(directory)
    files = sorted(directory.glob("*.npz"))
    if not files:
        raise FileNotFoundError(f"{directory}: no demonstration files (*.npz) found")
    return files
