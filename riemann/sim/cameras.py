"""Six RGB-D cameras around the ring table and the fused, cropped, down-sampled cloud.

Pipeline of one observation (paper section 5.1 and appendix A.5): render the six views,
lift every valid depth pixel to the world frame, fuse, crop to the 2 m cube at the table
centre, thin to one point per 12 mm voxel (finer than the ~16 mm spacing of 8192 points
on this scene; it bounds the sampler's cost whatever the camera distance), and
farthest-point sample the configured number of points (8192 by default) with open3d.
Each point keeps the id of the actor it came from, read from the renderer's
segmentation, so tests can count the points on the target object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
import sapien
from scipy.spatial import cKDTree

from riemann.data.pointcloud import crop_to_cube
from riemann.sim.builder import to_sapien

WIDTH, HEIGHT, FOVY = 320, 240, np.deg2rad(60.0)
CROP_CENTER, CROP_SIDE = (0.0, 0.0, 0.0), 2.0
VOXEL = 0.012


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

    def __init__(self, scene: sapien.Scene, n_points: int = 8192) -> None:
        self.scene = scene
        self.n_points = n_points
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
        return downsample(self.capture(), self.n_points)


def _voxel_first(cloud: Cloud, voxel: float) -> Cloud:
    """Keep the first point of every occupied voxel (keeps ids exact, deterministic)."""
    keys = np.floor(cloud.xyz / voxel).astype(np.int64)
    keys -= keys.min(axis=0)
    dims = keys.max(axis=0) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    _, first = np.unique(flat, return_index=True)
    first.sort()
    return Cloud(cloud.xyz[first], cloud.rgb[first], cloud.ids[first])


def downsample(cloud: Cloud, n_points: int) -> Cloud:
    """Crop to the 2 m cube, thin per voxel and farthest-point sample ``n_points``."""
    keep = np.all(np.abs(cloud.xyz - np.asarray(CROP_CENTER)) <= CROP_SIDE / 2, axis=1)
    xyz, rgb = crop_to_cube(cloud.xyz, cloud.rgb, CROP_CENTER, CROP_SIDE)
    thin = _voxel_first(Cloud(xyz, rgb, cloud.ids[keep]), VOXEL)
    if len(thin.xyz) <= n_points:
        return thin
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(thin.xyz.astype(np.float64)))
    sampled = np.asarray(pcd.farthest_point_down_sample(n_points).points)
    _, idx = cKDTree(thin.xyz).query(sampled)
    return Cloud(thin.xyz[idx], thin.rgb[idx], thin.ids[idx])
