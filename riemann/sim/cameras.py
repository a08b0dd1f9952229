"""Six RGB-D cameras around the ring table and the fused, cropped, down-sampled cloud.

Pipeline of one observation (paper section 5.1 and appendix A.5): render the six views,
lift every valid depth pixel to the world frame, fuse, crop to the 2 m cube at the table
centre, thin per voxel (it bounds the sampler's cost whatever the camera distance), and
farthest-point sample the configured number of points (8192 by default) with open3d.

Plain FPS spreads points evenly over visible area, and 1.6 m^2 of empty table top then
takes most of the cloud, leaving a target object a few hundred points. By default the
known static geometry therefore gets fixed shares of the points, each by its own FPS: the
table (slab, the steps between its regions and the robot's pedestal, found by the table's
geometry, :func:`riemann.sim.table.on_table`) ``TABLE_SHARE`` (15 %), and the robot arm
(the points within ``ROBOT_TOLERANCE`` of its model posed by its joint state,
:func:`riemann.sim.robot.robot_surface`, as a real robot filters itself from its cloud)
``ROBOT_SHARE`` (10 %). Both stay in the cloud, sparser. Everything else (receivers,
distractors, the target) shares the remaining 75 % by one plain FPS, so an object's points
are its visible area over that of the other movable things (the counts per task and
setting are in ``results/sim/oracle.md``). The movable objects are never told apart by
segmentation, and within them the sampling is plain FPS, so it does not depend on an
object's orientation. ``table_share=None`` gives the single plain FPS. Each point keeps
the id of the actor it came from, read from the renderer's segmentation, only so tests can
count the points on the target object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sapien
from scipy.spatial import cKDTree

from riemann.data.pointcloud import in_cube, voxel_first_indices
from riemann.data.sampling import farthest_point_indices
from riemann.sim.builder import to_sapien
from riemann.sim.robot import robot_surface
from riemann.sim.table import on_table

WIDTH, HEIGHT, FOVY = 320, 240, np.deg2rad(60.0)
CROP_CENTER, CROP_SIDE = (0.0, 0.0, 0.0), 2.0
VOXEL = 0.012
FINE_VOXEL = 0.008  # off the table, where most points go with a table share
TABLE_SHARE = 0.15
ROBOT_SHARE = 0.1
ROBOT_TOLERANCE = 0.006  # metres from the robot model's surface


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
        self,
        scene: sapien.Scene,
        n_points: int = 8192,
        table_share: float | None = TABLE_SHARE,
        robot: sapien.physx.PhysxArticulation | None = None,
    ) -> None:
        self.scene = scene
        self.n_points = n_points
        self.table_share = table_share
        self.robot = robot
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
        cloud = self.capture()
        robot = None if self.robot is None else robot_surface(self.robot)
        return downsample(cloud, self.n_points, self.table_share, robot)


def _voxel_first(cloud: Cloud, voxel: float) -> Cloud:
    """Keep the first point of every occupied voxel (keeps ids exact, deterministic)."""
    return _take(cloud, voxel_first_indices(cloud.xyz, voxel))


def _fps(cloud: Cloud, k: int) -> Cloud:
    """Farthest-point sample ``k`` points (all when there are no more), open3d's FPS."""
    return _take(cloud, farthest_point_indices(cloud.xyz, k))


def _take(cloud: Cloud, index: np.ndarray) -> Cloud:
    """The points at ``index`` (a boolean mask or indices), with their colours and ids."""
    return Cloud(cloud.xyz[index], cloud.rgb[index], cloud.ids[index])


def _concat(clouds: list[Cloud]) -> Cloud:
    return Cloud(
        np.concatenate([c.xyz for c in clouds]),
        np.concatenate([c.rgb for c in clouds]),
        np.concatenate([c.ids for c in clouds]),
    )


def downsample(
    cloud: Cloud,
    n_points: int,
    table_share: float | None = TABLE_SHARE,
    robot: np.ndarray | None = None,
    robot_share: float = ROBOT_SHARE,
) -> Cloud:
    """Crop to the 2 m cube, thin per voxel and farthest-point sample ``n_points``.

    With ``table_share`` None, one FPS over the whole cloud. With a share, the known
    static geometry gets fixed shares of the points, each by its own FPS: the table
    (slab, steps and pedestal, :func:`riemann.sim.table.on_table`) ``table_share`` and,
    when ``robot`` (points on the robot's surface at its joint state,
    :func:`riemann.sim.robot.robot_surface`) is given, the points within
    ``ROBOT_TOLERANCE`` of it ``robot_share``; everything else (receivers, objects) gets
    the remainder by one plain FPS. A group with fewer voxels than its share passes the
    unused points on to the rest. No renderer segmentation is used.
    """
    cropped = _take(cloud, in_cube(cloud.xyz, CROP_CENTER, CROP_SIDE))
    if table_share is None:
        return _fps(_voxel_first(cropped, VOXEL), n_points)
    on_tab = on_table(cropped.xyz)
    table = _voxel_first(_take(cropped, on_tab), VOXEL)
    rest = _voxel_first(_take(cropped, ~on_tab), FINE_VOXEL)
    groups = [(table, table_share)]
    if robot is not None and len(robot):
        dist, _ = cKDTree(robot).query(rest.xyz, distance_upper_bound=ROBOT_TOLERANCE)
        on_robot = dist < ROBOT_TOLERANCE
        groups.append((_take(rest, on_robot), robot_share))
        rest = _take(rest, ~on_robot)
    quota = [min(len(g.xyz), round(share * n_points)) for g, share in groups]
    k_rest = min(len(rest.xyz), n_points - sum(quota))
    if k_rest < n_points - sum(quota):  # too little else: static geometry fills up
        spare = n_points - sum(quota) - k_rest
        for i, (g, _) in enumerate(groups):
            extra = min(spare, len(g.xyz) - quota[i])
            quota[i] += extra
            spare -= extra
    parts = [_fps(rest, k_rest)] + [_fps(g, k) for (g, _), k in zip(groups, quota, strict=True)]
    return _concat(parts)
