"""Scene clouds from a user's files and cameras, in the world frame, as the policy takes them.

- :func:`read_cloud`: ``.npz`` (``xyz``, optional ``rgb``), ``.ply`` and ``.pcd`` (open3d),
  or ``.json``, an RGB-D capture description (:func:`read_capture`);
- :func:`write_cloud`: ``.npz``, ``.ply``, ``.pcd``;
- :func:`fuse_rgbd`: depth images of calibrated cameras lifted to one world-frame cloud.

Conventions: metres; colours (N, 3) in [0, 1]; cameras in OpenCV's frame (x right, y down,
z forward) with ``intrinsics`` K (3, 3) and ``extrinsics`` the camera-to-world pose (4, 4).
A cloud without colours (a PLY or PCD of positions only, a depth-only capture) gets a
mid-grey 0.5 everywhere and a warning: the policy then decides from geometry alone. The
model's own crop, voxel grid and point budget come after, in
:meth:`riemann.policy.RiEMannPolicy.predict`.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import open3d as o3d

GREY = 0.5  # the colour of points whose file has none
CLOUD_SUFFIXES = (".npz", ".ply", ".pcd", ".json")


def _grey(n: int, source: str) -> np.ndarray:
    warnings.warn(f"{source}: no colours; every point gets grey {GREY}", stacklevel=3)
    return np.full((n, 3), GREY, dtype=np.float32)


def checked_cloud(xyz, rgb, source: str) -> tuple[np.ndarray, np.ndarray]:
    """``(xyz float64, rgb float32 in [0, 1])`` from a user's arrays: 8-bit colours scaled,
    no colours made grey (with a warning); a ValueError naming ``source`` and the field."""
    xyz = np.asarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or len(xyz) == 0:
        raise ValueError(f"{source}: xyz must be a non-empty (N, 3) array, got {xyz.shape}")
    if not np.isfinite(xyz).all():
        raise ValueError(f"{source}: xyz has non-finite values")
    rgb = _grey(len(xyz), source) if rgb is None else np.asarray(rgb, dtype=np.float64)
    if rgb.shape != xyz.shape:
        raise ValueError(f"{source}: rgb must have the shape of xyz {xyz.shape}, got {rgb.shape}")
    if rgb.size and rgb.max() > 1.0 and rgb.max() <= 255.0:
        rgb = rgb / 255.0  # 8-bit colours
    if not (np.isfinite(rgb).all() and rgb.min() >= 0 and rgb.max() <= 1):
        raise ValueError(f"{source}: rgb must lie in [0, 1] (or 0-255), got another range")
    return xyz, rgb.astype(np.float32)


def read_cloud(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(xyz (N, 3) float64, rgb (N, 3) float32 in [0, 1])`` from ``path``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        with np.load(path, allow_pickle=False) as data:
            if "xyz" not in data:
                raise ValueError(f"{path}: expected an array 'xyz' (N, 3), found {list(data)}")
            return checked_cloud(data["xyz"], data.get("rgb"), str(path))
    if suffix in (".ply", ".pcd"):
        cloud = o3d.io.read_point_cloud(str(path))
        if not cloud.has_points():
            raise ValueError(f"{path}: not a point cloud open3d can read, or no points")
        rgb = np.asarray(cloud.colors) if cloud.has_colors() else None
        return checked_cloud(np.asarray(cloud.points), rgb, str(path))
    if suffix == ".json":
        return fuse_rgbd(read_capture(path))
    raise ValueError(f"{path}: unknown cloud format {suffix!r}; expected one of {CLOUD_SUFFIXES}")


def read_hand_mask(path: str | Path, scene: str | Path) -> np.ndarray:
    """A ``.npy`` of the robot's own points in the scene file ``scene``. A fused RGB-D
    capture is refused: the order of its points is ours, not the recording's."""
    path, scene = Path(path), Path(scene)
    if scene.suffix.lower() == ".json":
        raise ValueError(f"{path}: a hand mask needs a point-cloud scene file, not {scene.name}")
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: expected a .npy (N,) bool array ({e})") from e


def write_cloud(path: str | Path, xyz: np.ndarray, rgb: np.ndarray) -> Path:
    """Write a cloud as ``.npz``, ``.ply`` or ``.pcd`` (by the suffix), atomically."""
    from riemann.files import atomic_write

    path = Path(path)
    xyz, rgb = checked_cloud(xyz, rgb, str(path))
    suffix = path.suffix.lower()
    if suffix == ".npz":
        with atomic_write(path, binary=True) as f:
            np.savez(f, xyz=xyz, rgb=rgb)
        return path
    if suffix not in (".ply", ".pcd"):
        raise ValueError(f"{path}: can write .npz, .ply or .pcd, not {suffix!r}")
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    cloud.colors = o3d.utility.Vector3dVector(rgb.astype(np.float64))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")  # open3d picks the format by suffix
    if not o3d.io.write_point_cloud(str(tmp), cloud, write_ascii=False):
        raise OSError(f"{path}: open3d could not write it")
    tmp.replace(path)
    return path


@dataclass(frozen=True)
class RGBDFrame:
    """One calibrated RGB-D image: metres are ``depth / depth_scale``; pixels with depth 0,
    non-finite or beyond ``max_depth`` metres are dropped."""

    depth: np.ndarray  # (H, W)
    intrinsics: np.ndarray  # (3, 3) K
    extrinsics: np.ndarray  # (4, 4) camera-to-world
    color: np.ndarray | None = None  # (H, W, 3), 8-bit or in [0, 1]
    depth_scale: float = 1.0
    max_depth: float = 10.0
    name: str = "frame"

    def __post_init__(self) -> None:
        check_intrinsics(self.intrinsics, self.name)
        check_rigid(self.extrinsics, self.name)
        if np.ndim(self.depth) != 2:
            raise ValueError(
                f"{self.name}: depth must be an (H, W) image, got {np.shape(self.depth)}"
            )
        if self.color is not None and np.shape(self.color) != (*np.shape(self.depth), 3):
            raise ValueError(
                f"{self.name}: color must be (H, W, 3) like depth {np.shape(self.depth)}, "
                f"got {np.shape(self.color)}"
            )
        if not self.depth_scale > 0:
            raise ValueError(f"{self.name}: depth_scale must be positive, got {self.depth_scale}")


def check_intrinsics(K, name: str) -> None:
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.isfinite(K).all():
        raise ValueError(f"{name}: intrinsics must be a finite 3x3 matrix, got shape {K.shape}")
    if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]):
        raise ValueError(
            f"{name}: intrinsics must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]], fx, fy > 0"
        )


def check_rigid(T, name: str, tol: float = 1e-4) -> None:
    """Raise unless ``T`` is a 4x4 rigid motion (rotation with det +1, last row 0 0 0 1)."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise ValueError(f"{name}: extrinsics must be a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if (
        not np.allclose(T[3], [0, 0, 0, 1], atol=tol)
        or not np.allclose(R.T @ R, np.eye(3), atol=tol)
        or np.linalg.det(R) < 0
    ):
        raise ValueError(
            f"{name}: extrinsics are not a rigid motion (need an orthonormal rotation with "
            "det +1 and last row 0 0 0 1; scale, shear or a mirror are not camera poses)"
        )


def frame_points(frame: RGBDFrame) -> tuple[np.ndarray, np.ndarray | None]:
    """The valid pixels of one frame lifted to the world frame: (M, 3) and colours or None."""
    z = np.asarray(frame.depth, dtype=np.float64) / frame.depth_scale
    v, u = np.indices(z.shape, dtype=np.float64)
    valid = np.isfinite(z) & (z > 0) & (z <= frame.max_depth)
    K = np.asarray(frame.intrinsics, dtype=np.float64)
    fx, s, cx, fy, cy = K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]
    zs, us, vs = z[valid], u[valid], v[valid]
    y = (vs - cy) * zs / fy
    x = ((us - cx) * zs - s * y) / fx
    T = np.asarray(frame.extrinsics, dtype=np.float64)
    xyz = np.stack([x, y, zs], 1) @ T[:3, :3].T + T[:3, 3]
    if frame.color is None:
        return xyz, None
    color = np.asarray(frame.color)[valid].astype(np.float64)
    return xyz, color / 255.0 if np.asarray(frame.color).dtype == np.uint8 else color


def fuse_rgbd(frames: list[RGBDFrame]) -> tuple[np.ndarray, np.ndarray]:
    """One world-frame cloud from every frame's valid pixels."""
    if not frames:
        raise ValueError("fuse_rgbd: no frames")
    parts = [frame_points(f) for f in frames]
    xyz = np.concatenate([p[0] for p in parts])
    if len(xyz) == 0:
        raise ValueError(f"{frames[0].name}...: no valid depth pixel in any frame")
    colours = [p[1] for p in parts]
    rgb = None if any(c is None for c in colours) else np.concatenate(colours)
    return checked_cloud(xyz, rgb, frames[0].name)


def _image(path: Path) -> np.ndarray:
    if path.suffix.lower() == ".npy":
        return np.load(path, allow_pickle=False)
    image = o3d.io.read_image(str(path))
    array = np.asarray(image)
    if array.size == 0:
        raise ValueError(f"{path}: not an image open3d can read")
    return array


def read_capture(path: str | Path) -> list[RGBDFrame]:
    """The frames of an RGB-D capture description, a JSON file::

        {"frames": [{"depth": "cam0_depth.png", "color": "cam0_color.png",
                     "intrinsics": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]],
                     "extrinsics": [[...4x4 camera-to-world...]],
                     "depth_scale": 1000.0, "max_depth": 3.0}, ...]}

    Images are paths relative to the JSON file: 16-bit PNG or ``.npy`` depth, PNG, JPEG or
    ``.npy`` colour (optional). Every error names the file and the frame.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        spec = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not JSON ({e})") from e
    if not isinstance(spec, dict) or not isinstance(spec.get("frames"), list) or not spec["frames"]:
        raise ValueError(f'{path}: expected {{"frames": [ ... ]}} with at least one frame')
    frames = []
    for i, f in enumerate(spec["frames"]):
        name = f"{path}: frame {i}"
        for key in ("depth", "intrinsics", "extrinsics"):
            if key not in f:
                raise ValueError(
                    f"{name}: missing {key!r} (a depth image needs intrinsics and extrinsics)"
                )
        depth_file, color_file = path.parent / f["depth"], f.get("color")
        for file in (depth_file, None if color_file is None else path.parent / color_file):
            if file is not None and not file.is_file():
                raise FileNotFoundError(f"{name}: no such image {file}")
        frames.append(
            RGBDFrame(
                depth=_image(depth_file),
                intrinsics=np.asarray(f["intrinsics"], dtype=np.float64),
                extrinsics=np.asarray(f["extrinsics"], dtype=np.float64),
                color=None if color_file is None else _image(path.parent / color_file),
                depth_scale=float(f.get("depth_scale", 1.0)),
                max_depth=float(f.get("max_depth", 10.0)),
                name=name,
            )
        )
    return frames
