"""Six RGB-D cameras around the ring table and the fused, cropped, down-sampled cloud.

Pipeline of one observation (paper section 5.1 and appendix A.5): render the six views,
lift every valid depth pixel to the world frame, fuse, crop to the 2 m cube at the table
centre, thin per voxel (it bounds the sampler's cost whatever the camera distance), and
farthest-point sample the configured number of points (8192 by default) with open3d.

Plain FPS spreads points evenly over visible area, and 1.6 m^2 of empty table top then
takes about 70 % of the cloud: a mug keeps about 190 points, the plane model about 70.
By default the table's slab (known, static geometry) therefore gets a fixed share of the
points (``TABLE_SHARE``, 20 %) and the rest of the scene (robot, receivers, objects) the
remainder, each by its own FPS: the mug then keeps about 570 points, the faucet about
580, the plane about 135. Within the objects the sampling is still plain FPS, so it does
not depend on an object's orientation. ``table_share=None`` gives the single plain FPS.
Each point keeps the id of the actor it came from, read from the renderer's
segmentation, so tests can count the points on the target object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
import sapien
from scipy.spatial import cKDTree

from riemann.sim.builder import to_sapien
from riemann.sim.table import on_table_slab

WIDTH, HEIGHT, FOVY = 320, 240, np.deg2rad(60.0)
CROP_CENTER, CROP_SIDE = (0.0, 0.0, 0.0), 2.0
VOXEL = 0.012
FINE_VOXEL = 0.008  # off the table, where most points go with a table share
TABLE_SHARE = 0.2


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """4x4 pose of a SAPIEN camera entity (x forward, y left, z up) at ``eye``."""
    forward = np.asarray(target, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    left = np.cross([0.0, 0.0, 1.0], forward)
    left /= np.linalg.norm(left)
    T = np.eye(4)
    T[:3, :3] = np.stack([forward, left, np.cross(forward, left)], axis=1)
    T[:3, 3] = eye
    return T


def camera_poses() -> list[np.ndarray]:
    """Six views: four low around the table, two high, all aimed near the centre."""
    poses = []
    for i, az in enumerate(np.deg2rad([30, 90, 150, 210, 270, 330])):
        high = i % 2 == 1
        radius, height = (0.9, 1.35) if high else (1.35, 0.75)
        eye = np.array([radius * np.cos(az), radius * np.sin(az), height])
        target = np.array([0.25 * np.cos(az), 0.25 * np.sin(az), 0.0])
        poses.append(look_at(eye, target))
    return poses


@dataclass
class Cloud:
    """A fused cloud: ``xyz`` (N, 3) and ``rgb`` (N, 3) float32, ``ids`` (N,) actor ids."""

    xyz: np.ndarray
    rgb: np.ndarray
    ids: np.ndarray


class CameraRig:
    """The six cameras of one scene and the fusion pipeline."""

    def __init__(
        self, scene: sapien.Scene, n_points: int = 8192, table_share: float | None = TABLE_SHARE
    ) -> None:
        self.scene = scene
        self.n_points = n_points
        self.table_share = table_share
        self.cameras = []
        for i, pose in enumerate(camera_poses()):
            cam = scene.add_camera(f"camera_{i}", WIDTH, HEIGHT, FOVY, 0.05, 4.0)
            cam.set_local_pose(to_sapien(pose))
            self.cameras.append(cam)

    def capture(self) -> Cloud:
        """Render all views and fuse them in the world frame (no crop, no sampling)."""
        self.scene.update_render()
        xyz, rgb, ids = [], [], []
        for cam in self.cameras:
            cam.take_picture()
            pos = cam.get_picture("Position")  # OpenGL camera frame, w = depth flag
            valid = pos[..., 3] < 1.0
            model = cam.get_model_matrix()
            pts = pos[..., :3][valid] @ model[:3, :3].T + model[:3, 3]
            xyz.append(pts.astype(np.float32))
            rgb.append(cam.get_picture("Color")[..., :3][valid])
            ids.append(cam.get_picture("Segmentation")[..., 1][valid])
        return Cloud(
            np.concatenate(xyz),
            np.clip(np.concatenate(rgb), 0, 1).astype(np.float32),
            np.concatenate(ids).astype(np.int64),
        )

    def observe(self) -> Cloud:
        """One observation: capture, crop, voxel-thin and farthest-point sample."""
        return downsample(self.capture(), self.n_points, self.table_share)


def _voxel_first(cloud: Cloud, voxel: float) -> Cloud:
    """Keep the first point of every occupied voxel (keeps ids exact, deterministic)."""
    keys = np.floor(cloud.xyz / voxel).astype(np.int64)
    keys -= keys.min(axis=0)
    dims = keys.max(axis=0) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    _, first = np.unique(flat, return_index=True)
    first.sort()
    return Cloud(cloud.xyz[first], cloud.rgb[first], cloud.ids[first])


def _fps(cloud: Cloud, k: int) -> Cloud:
    """Farthest-point sample ``k`` points (all when there are no more), open3d's FPS."""
    if len(cloud.xyz) <= k:
        return cloud
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.xyz.astype(np.float64)))
    sampled = np.asarray(pcd.farthest_point_down_sample(k).points)
    _, idx = cKDTree(cloud.xyz).query(sampled)
    return Cloud(cloud.xyz[idx], cloud.rgb[idx], cloud.ids[idx])


def _take(cloud: Cloud, mask: np.ndarray) -> Cloud:
    return Cloud(cloud.xyz[mask], cloud.rgb[mask], cloud.ids[mask])


def downsample(cloud: Cloud, n_points: int, table_share: float | None = TABLE_SHARE) -> Cloud:
    """Crop to the 2 m cube, thin per voxel and farthest-point sample ``n_points``.

    With ``table_share`` None, one FPS over the whole cloud. With a share, the table's
    slab (known static geometry, :func:`riemann.sim.table.on_table_slab`) gets that share
    of the points and everything else (robot, objects) the rest, each by its own FPS, so
    the objects are not starved by 1.6 m^2 of empty table top.
    """
    keep = np.all(np.abs(cloud.xyz - np.asarray(CROP_CENTER)) <= CROP_SIDE / 2, axis=1)
    cropped = _take(cloud, keep)
    if table_share is None:
        return _fps(_voxel_first(cropped, VOXEL), n_points)
    slab = on_table_slab(cropped.xyz)
    table = _voxel_first(_take(cropped, slab), VOXEL)
    rest = _voxel_first(_take(cropped, ~slab), FINE_VOXEL)
    k_rest = min(len(rest.xyz), n_points - min(len(table.xyz), round(table_share * n_points)))
    a, b = _fps(rest, k_rest), _fps(table, n_points - k_rest)
    return Cloud(
        np.concatenate([a.xyz, b.xyz]),
        np.concatenate([a.rgb, b.rgb]),
        np.concatenate([a.ids, b.ids]),
    )
