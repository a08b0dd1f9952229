"""The Franka Panda at the table centre and the floating Panda hand that executes actions.

The arm (``panda_v2.urdf``) stands at the world origin in a fixed ready pose facing the
semicircle: it is part of the scene and of the point cloud, but its collision shapes are
switched off, since the floating hand stands in for it (paper appendix A.5 uses pre-defined
pre-poses "to eliminate the unnecessary influence of the motion planners").

The floating hand (``panda_v2_gripper.urdf``: three prismatic and three revolute root
joints, then the hand and two fingers) has a fixed root whose pose this module re-sets at
the start of every straight-line motion to the motion's orientation, so the rotary joints
stay near zero (far from the Euler-angle singularity) and only the prismatic drives move.

End-effector pose convention: the pose is the tool centre point (TCP) frame, 0.1034 m from
the hand's flange along the approach axis, between the fingertip pads; its axes are the
hand's (column 2 approach, column 1 finger closing), as in :mod:`riemann.geometry`.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d
import sapien

from riemann.sim.builder import robot_asset_dir, to_matrix, to_sapien

TCP_OFFSET = 0.1034
FINGER_OPEN = 0.04
FINGER_CLOSED_TARGET = -0.01  # squeeze: the drive pushes past contact
PARK = np.array([0.0, 0.0, 3.0])  # far above the 2 m crop cube: out of every cloud
READY_QPOS = np.array([np.pi / 2, -0.6, 0.0, -2.3, 0.0, 1.75, 0.785, 0.04, 0.04])


VISUAL_FRACTION = 0.1
_SIMPLIFIED: dict[tuple[str, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _decimated(shape: sapien.render.RenderShapeTriangleMesh, index: int, part):
    """Vertices, triangles and normals of one mesh part at ``VISUAL_FRACTION`` of its
    triangles (computed once per process)."""
    key = (shape.filename, index)
    if key not in _SIMPLIFIED:
        mesh = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(np.asarray(part.vertices, dtype=np.float64)),
            o3d.utility.Vector3iVector(np.asarray(part.triangles)),
        )
        mesh = mesh.remove_duplicated_vertices().remove_degenerate_triangles()
        target = max(200, int(len(part.triangles) * VISUAL_FRACTION))
        mesh = mesh.simplify_quadric_decimation(target)
        mesh.compute_vertex_normals()
        _SIMPLIFIED[key] = (
            np.asarray(mesh.vertices, dtype=np.float32),
            np.asarray(mesh.triangles, dtype=np.uint32),
            np.asarray(mesh.vertex_normals, dtype=np.float32),
        )
    return _SIMPLIFIED[key]


def simplify_visuals(art: sapien.physx.PhysxArticulation) -> None:
    """Replace the links' visual meshes by decimated copies in their base colours.

    The Panda's visual meshes hold 135k triangles; rasterised six times on a CPU they cost
    most of an observation (0.5 s of 0.6 s here). A tenth of the triangles looks the same
    at the cloud's 1 cm spacing and renders in a fraction of the time. Collision shapes
    and renderer ids are untouched.
    """
    for link in art.get_links():
        entity = link.entity
        old = entity.find_component_by_type(sapien.render.RenderBodyComponent)
        if old is None:
            continue
        new = sapien.render.RenderBodyComponent()
        for shape in old.render_shapes:
            for i, part in enumerate(shape.parts):
                v, f, n = _decimated(shape, i, part)
                color = list(part.material.base_color)
                mat = sapien.render.RenderMaterial(base_color=color, roughness=0.6)
                simple = sapien.render.RenderShapeTriangleMesh(
                    v, f, n, np.zeros((len(v), 2), np.float32), mat
                )
                simple.local_pose = shape.local_pose
                simple.scale = shape.scale
                new.attach(simple)
        entity.remove_component(old)
        entity.add_component(new)


SURFACE_SPACING = 0.003  # metres between the robot's surface samples (on average)
_LINK_SAMPLES: dict[tuple[str, str], np.ndarray] = {}


def _link_samples(link) -> np.ndarray:
    """Points on one link's visual meshes, in the link frame, about ``SURFACE_SPACING``
    apart (computed once per process and link)."""
    entity = link.entity
    key = (link.articulation.name, entity.name)
    if key not in _LINK_SAMPLES:
        body = entity.find_component_by_type(sapien.render.RenderBodyComponent)
        pts = [np.zeros((0, 3))]
        rng = np.random.default_rng(0)
        for shape in [] if body is None else body.render_shapes:
            T = to_matrix(shape.local_pose)
            for part in shape.parts:
                v = np.asarray(part.vertices, dtype=np.float64) * np.asarray(shape.scale)
                tri = v[np.asarray(part.triangles, dtype=np.int64)]
                area = 0.5 * np.linalg.norm(
                    np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1
                )
                n = int(np.ceil(area.sum() / SURFACE_SPACING**2))
                if n == 0:
                    continue
                face = rng.choice(len(tri), n, p=area / area.sum())
                u, w = rng.random((2, n))
                flip = u + w > 1
                u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
                a, b, c = tri[face, 0], tri[face, 1], tri[face, 2]
                local = a + u[:, None] * (b - a) + w[:, None] * (c - a)
                pts.append(local @ T[:3, :3].T + T[:3, 3])
        _LINK_SAMPLES[key] = np.concatenate(pts)
    return _LINK_SAMPLES[key]


def robot_surface(art: sapien.physx.PhysxArticulation) -> np.ndarray:
    """Points on the robot's visual surface at its current joint state: (M, 3), world.

    Only the robot model and its link poses (forward kinematics of the joint state) go
    in, no renderer segmentation: a real set-up filters its own robot from the cloud the
    same way.
    """
    out = []
    for link in art.get_links():
        local = _link_samples(link)
        if len(local):
            T = to_matrix(link.entity.pose)
            out.append(local @ T[:3, :3].T + T[:3, 3])
    return np.concatenate(out) if out else np.zeros((0, 3))


def load_panda_arm(scene: sapien.Scene) -> sapien.physx.PhysxArticulation:
    """The Panda arm at the origin, fixed in its ready pose, visible, colliding with nothing."""
    loader = scene.create_urdf_loader()
    loader.fix_root_link = True
    arm = loader.load(str(robot_asset_dir() / "panda_v2.urdf"))
    arm.set_name("panda_arm")
    for link in arm.get_links():
        link.disable_gravity = True
        for shape in link.get_collision_shapes():
            shape.set_collision_groups([0, 0, 0, 0])
    for joint, q in zip(arm.get_active_joints(), READY_QPOS, strict=True):
        joint.set_drive_properties(stiffness=1e4, damping=1e3)
        joint.set_drive_target(q)
    arm.set_qpos(READY_QPOS)
    simplify_visuals(arm)
    return arm


class FloatingGripper:
    """A floating Panda hand driven along straight lines at fixed orientation."""

    def __init__(self, scene: sapien.Scene) -> None:
        loader = scene.create_urdf_loader()
        loader.fix_root_link = True
        self.scene = scene
        self.art = loader.load(str(robot_asset_dir() / "panda_v2_gripper.urdf"))
        self.art.set_name("gripper")
        simplify_visuals(self.art)
        joints = self.art.get_active_joints()
        self.root_joints, self.fingers = joints[:6], joints[6:]
        for link in self.art.get_links():
            link.disable_gravity = True
        for j in self.root_joints[:3]:
            j.set_friction(0.0)
            j.set_drive_properties(stiffness=4000.0, damping=400.0, force_limit=200.0)
        for j in self.root_joints[3:]:
            j.set_friction(0.0)
            j.set_drive_properties(stiffness=2000.0, damping=200.0, force_limit=200.0)
        for j in self.fingers:
            j.set_friction(0.0)
            j.set_drive_properties(stiffness=1000.0, damping=60.0, force_limit=60.0)
        self.tcp_link = next(li for li in self.art.get_links() if li.name == "panda_hand_tcp")
        self.finger_links = [li for li in self.art.get_links() if "finger" in li.name]
        self._rotation = np.eye(3)
        self._target = np.zeros(3)
        self._finger = FINGER_OPEN
        self.park()

    # -- poses -------------------------------------------------------------------------
    def tcp_pose(self) -> np.ndarray:
        """The current TCP pose in the world: (4, 4)."""
        return to_matrix(self.tcp_link.entity_pose)

    def _hand_position(self, tcp: np.ndarray) -> np.ndarray:
        return tcp[:3, 3] - TCP_OFFSET * tcp[:3, 2]

    def teleport(self, tcp: np.ndarray, finger: float | None = None) -> None:
        """Put the hand at TCP pose ``tcp`` at once (no physics in between)."""
        self._rotation = tcp[:3, :3].copy()
        root = np.eye(4)
        root[:3, :3] = self._rotation
        self.art.set_root_pose(to_sapien(root))
        self._target = self._rotation.T @ self._hand_position(tcp)
        if finger is not None:
            self._finger = finger
        q = np.concatenate([self._target, np.zeros(3), [max(self._finger, 0.0)] * 2])
        self.art.set_qpos(q)
        self.art.set_qvel(np.zeros_like(q))
        self._apply_targets()

    def park(self) -> None:
        """Move the hand far above the table, out of the cameras' crop."""
        tcp = np.eye(4)
        tcp[:3, 3] = PARK
        self.teleport(tcp, FINGER_OPEN)

    def _apply_targets(self) -> None:
        for j, q in zip(self.root_joints, [*self._target, 0.0, 0.0, 0.0], strict=True):
            j.set_drive_target(float(q))
        for j in self.fingers:
            j.set_drive_target(float(self._finger))

    # -- motion ------------------------------------------------------------------------
    def move_to(self, position: np.ndarray, speed: float = 0.25, settle: int = 40) -> float:
        """Drive the TCP in a straight line to world ``position`` at the current orientation.

        Returns the remaining distance (m) between the TCP and ``position`` after the
        motion and ``settle`` extra steps: large when something blocked the hand.
        """
        start = self._target.copy()
        goal = self._rotation.T @ (np.asarray(position) - TCP_OFFSET * self._rotation[:, 2])
        dt = self.scene.get_timestep()
        n = max(1, int(np.ceil(np.linalg.norm(goal - start) / (speed * dt))))
        for i in range(1, n + 1):
            self._target = start + (goal - start) * i / n
            self._apply_targets()
            self.scene.step()
        self.step(settle)
        return float(np.linalg.norm(self.tcp_pose()[:3, 3] - position))

    def set_fingers(self, target: float, steps: int = 60) -> None:
        """Drive both fingers towards ``target`` (0.04 open, negative squeezes) and wait."""
        self._finger = target
        self._apply_targets()
        self.step(steps)

    def step(self, n: int) -> None:
        """Advance the simulation ``n`` steps with the current drive targets."""
        for _ in range(n):
            self.scene.step()
