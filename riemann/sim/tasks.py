"""The three tasks: their objects, the scripted expert's targets and physics-checked stages.

Expert targets are fixed in object frames, so they move exactly with the objects:

* pick: ``T_pick = T_object @ G`` with the grasp ``G`` fixed in the object's frame;
* place: ``T_place = T_receiver @ H @ inv(T_object_in_gripper)``, with the object's goal
  pose ``H`` fixed in the receiver's frame and the grasp as it really is after the pick
  (read from the simulation);
* faucet: the push pose at the lever's tip and, every control step, the opening
  direction (the lever's tangent), both in the handle's current frame.

Execution: the floating hand is put at a pre-pose and moves in a straight line to the
commanded pose. For pick and grasp the pre-pose is 10 cm back along the approach axis;
for place it is the goal shifted along the receiver's insertion axis (out along the peg
for the rack, out of the open front for the shelf), since a handle slides onto a peg along
the peg. Outcomes are read from the simulated state:

* pick: the object rose at least 10 cm with the hand that lifted it by 15 cm;
* mug place: 2 s after release the mug rests on the rack, above the table, not touching it;
* plane place: 2 s after release the plane rests, level within 20 degrees, on the shelf's
  supports (above the bottom board, which it must not touch);
* faucet turn: the handle turned at least 60 degrees from where it started.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import sapien
import trimesh
from scipy.spatial.transform import Rotation

from riemann.assets import (
    NEW_FAUCETS,
    NEW_MUGS,
    NEW_PLANES,
    TRAIN_FAUCETS,
    TRAIN_MUGS,
    TRAIN_PLANES,
    RackParams,
    ShelfParams,
    distractor_parts,
    faucet_base_parts,
    faucet_handle_parts,
    load_user_parts,
    mug_parts,
    peg_frame,
    plane_parts,
    rack_parts,
    shelf_parts,
)
from riemann.assets.mug import mug_keypoints
from riemann.sim.builder import build_actor, build_revolute, physx_body, to_matrix, to_sapien
from riemann.sim.robot import FINGER_CLOSED_TARGET, FINGER_OPEN, FloatingGripper
from riemann.sim.settings import STAGES, Layout, Placement
from riemann.sim.table import REGIONS, height_at

PRE_DISTANCE = 0.1
LIFT = 0.15
TURN_THRESHOLD = np.deg2rad(60.0)
TURN_STEP = 0.015
TURN_MAX_STEPS = 14
SETTLE_STEPS = 480  # 2 s at 1/240 s
Direction = np.ndarray | Callable[[np.ndarray, np.ndarray], np.ndarray]

# Corners of boxes bounding the Panda hand and its fingers, in the TCP frame.
_HAND_BOX = ((-0.032, 0.032), (-0.105, 0.105), (-0.115, -0.04))
_FINGER_BOX = ((-0.012, 0.012), (-0.065, 0.065), (-0.045, 0.011))


def _box_corners(box) -> np.ndarray:
    return np.array([[x, y, z] for x in box[0] for y in box[1] for z in box[2]])


_KEYPOINTS = np.concatenate([_box_corners(_HAND_BOX), _box_corners(_FINGER_BOX)])


def frame(x: np.ndarray, y: np.ndarray, z: np.ndarray, t: np.ndarray) -> np.ndarray:
    """A 4x4 pose from axis columns and a translation."""
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, t
    return T


def hand_points(tcp: np.ndarray) -> np.ndarray:
    """World points bounding the hand and fingers at TCP pose ``tcp``: (K, 3)."""
    return _KEYPOINTS @ tcp[:3, :3].T + tcp[:3, 3]


def lowest_point(parts: list[trimesh.Trimesh], pose: np.ndarray) -> float:
    """Lowest world z of ``parts`` placed at ``pose``."""
    v = np.concatenate([p.vertices for p in parts])
    return float((v @ pose[:3, :3].T + pose[:3, 3])[:, 2].min())


def placement_pose(place: Placement, parts: list[trimesh.Trimesh], drop: float) -> np.ndarray:
    """World pose of an object at ``place``, its lowest point ``drop`` above the table."""
    T = np.eye(4)
    T[:3, :3] = place.initial_rotation()
    T[:2, 3] = place.xy
    T[2, 3] = REGIONS[place.region].height - lowest_point(parts, T) + drop
    return T


@dataclass
class Obstacle:
    """A vertical cylinder the hand must keep out of (receivers, distractors)."""

    xy: np.ndarray
    radius: float
    top: float

    def hit(self, pts: np.ndarray) -> bool:
        inside = np.linalg.norm(pts[:, :2] - self.xy, axis=1) < self.radius
        return bool(np.any(inside & (pts[:, 2] < self.top)))


def result(success: bool, reason: str) -> dict:
    """The dict every ``execute`` returns."""
    return {"success": bool(success), "reason": reason}


class Task:
    """Common machinery: objects, the gripper, contacts, the feasibility test."""

    name: str = ""
    target_parts: list[trimesh.Trimesh]
    receiver_pose: np.ndarray | None = None

    def __init__(
        self,
        scene: sapien.Scene,
        layout: Layout,
        gripper: FloatingGripper,
        user_mesh: str | None = None,
    ) -> None:
        self.scene, self.layout, self.gripper = scene, layout, gripper
        self.stages = STAGES[self.name]
        self.user_mesh = user_mesh
        self.obstacles: list[Obstacle] = []
        self.distractors = []
        for i, (kind, seed, place) in enumerate(layout.distractors):
            parts = distractor_parts(kind, seed)
            self.distractors.append(
                build_actor(
                    scene, parts, f"distractor_{i}_{kind}", placement_pose(place, parts, 0.002)
                )
            )
            self.obstacles.append(Obstacle(place.xy, 0.075, REGIONS[place.region].height + 0.2))

    # -- state -------------------------------------------------------------------------
    @property
    def target_entity(self) -> sapien.Entity:
        raise NotImplementedError

    def target_pose(self) -> np.ndarray:
        """World pose of the target object (the faucet's base for Turn Faucet)."""
        return to_matrix(self.target_entity.pose)

    def settle(self, steps: int) -> None:
        """Let physics settle the dropped objects (gripper parked)."""
        for _ in range(steps):
            self.scene.step()

    def resting(self) -> str | None:
        """Why the settled scene is unusable (object off the table or moving), else None."""
        return None

    def feasible(self) -> str | None:
        """Why the expert's first action cannot be executed, or None when it can."""
        return None

    def meta(self) -> dict:
        """Instances, their parameters and object poses for the demonstration metadata."""
        out = {
            "instance": self.layout.instance,
            "user_mesh": self.user_mesh,
            "instance_params": _jsonable(asdict(self.params)),
            "target_pose": self.target_pose().tolist(),
            "distractors": [
                {"kind": kind, "seed": seed, "pose": to_matrix(actor.pose).tolist()}
                for (kind, seed, _), actor in zip(
                    self.layout.distractors, self.distractors, strict=True
                )
            ],
        }
        if self.receiver_pose is not None:
            out["receiver_pose"] = self.receiver_pose.tolist()
        return out

    def touching(self, a: sapien.Entity, b: sapien.Entity) -> bool:
        """Whether entities ``a`` and ``b`` are in contact now."""
        for c in self.scene.get_contacts():
            pair = {c.bodies[0].entity.per_scene_id, c.bodies[1].entity.per_scene_id}
            if pair == {a.per_scene_id, b.per_scene_id} and any(
                np.linalg.norm(p.impulse) > 1e-6 or p.separation < 1e-3 for p in c.points
            ):
                return True
        return False

    def path_clear(self, tcp: np.ndarray, pre: np.ndarray, margin: float = 0.004) -> str | None:
        """Why the hand would hit the table or an obstacle between ``pre`` and ``tcp``."""
        for s in np.linspace(0.0, 1.0, 5):
            T = tcp.copy()
            T[:3, 3] = (1 - s) * pre[:3, 3] + s * tcp[:3, 3]
            pts = hand_points(T)
            if np.any(pts[:, 2] < height_at(pts[:, :2]) + margin):
                return "the hand would hit the table"
            if any(o.hit(pts) for o in self.obstacles):
                return "the hand would hit another object"
        return None

    # -- shared stage logic ------------------------------------------------------------
    def pick(self, pose: np.ndarray, target: sapien.Entity) -> dict:
        """Pre-grasp, approach, close, lift; success when ``target`` rose with the hand."""
        g = self.gripper
        pre = pose.copy()
        pre[:3, 3] -= PRE_DISTANCE * pose[:3, 2]
        g.teleport(pre, FINGER_OPEN)
        if g.move_to(pose[:3, 3]) > 0.01:
            return result(False, "collision on approach: the hand could not reach the pose")
        z0 = to_matrix(target.pose)[2, 3]
        g.set_fingers(FINGER_CLOSED_TARGET, 80)
        g.move_to(g.tcp_pose()[:3, 3] + [0.0, 0.0, LIFT])
        rise = to_matrix(target.pose)[2, 3] - z0
        if rise < 0.1:
            return result(
                False, f"missed grasp: the object rose {rise * 100:.1f} cm, not with the hand"
            )
        return result(True, "lifted")

    def held(self, target: sapien.Entity) -> bool:
        """Whether ``target`` is between the fingers (touching both)."""
        fingers = [li.entity for li in self.gripper.finger_links]
        return all(self.touching(f, target) for f in fingers)

    def carry_to(self, tcp: np.ndarray, target: sapien.Entity) -> None:
        """Teleport the hand to ``tcp`` together with the object it holds."""
        rel = np.linalg.inv(self.gripper.tcp_pose()) @ to_matrix(target.pose)
        self.gripper.teleport(tcp)
        body = physx_body(target)
        body.set_pose(to_sapien(tcp @ rel))
        body.set_linear_velocity([0, 0, 0])
        body.set_angular_velocity([0, 0, 0])
        self.gripper.step(20)

    def insert_and_release(
        self, pose: np.ndarray, pre: np.ndarray, target: sapien.Entity
    ) -> str | None:
        """Carry to ``pre``, move to ``pose``, open, back off; why it failed, or None."""
        g = self.gripper
        if not self.held(target):
            return "the object is not in the gripper (the pick failed or it slipped out)"
        self.carry_to(pre, target)
        if g.move_to(pose[:3, 3], speed=0.15) > 0.015:
            return "collision on approach: the held object was blocked before the goal"
        g.set_fingers(FINGER_OPEN, 60)
        g.move_to(g.tcp_pose()[:3, 3] - 0.08 * pose[:3, 2])
        g.park()
        g.step(SETTLE_STEPS)
        return None


class MugOnRack(Task):
    """Pick the mug by its rim (opposite the handle); hang it by the handle on the top peg."""

    name = "mug_on_rack"

    def __init__(self, scene, layout, gripper, user_mesh=None):
        super().__init__(scene, layout, gripper, user_mesh)
        self.params = {**TRAIN_MUGS, **NEW_MUGS}[layout.instance]
        self.target_parts = (
            load_user_parts(user_mesh, self.params.color) if user_mesh else mug_parts(self.params)
        )
        self.rack_params = RackParams()
        self.rack_pose = placement_pose(layout.receiver, rack_parts(self.rack_params), 0.0)
        self.receiver_pose = self.rack_pose
        self.rack = build_actor(
            scene, rack_parts(self.rack_params), "rack", self.rack_pose, "static"
        )
        self.obstacles.append(Obstacle(layout.receiver.xy, 0.17, self.rack_pose[2, 3] + 0.7))
        self.rim, self.hole = mug_keypoints(self.target_parts)
        drop = 0.0015 if layout.target.rotation is None else 0.02
        self.mug = build_actor(
            scene,
            self.target_parts,
            "mug",
            placement_pose(layout.target, self.target_parts, drop),
            density=400.0,
        )

    @property
    def target_entity(self):
        return self.mug

    def grasp(self) -> np.ndarray:
        """``G``: the TCP in the mug frame, approaching the rim from above, closing radially."""
        return frame(np.array([0, 1.0, 0]), np.array([1.0, 0, 0]), np.array([0, 0, -1.0]), self.rim)

    def hang_pose(self) -> np.ndarray:
        """``H``: the mug in the rack frame with the top peg through its handle hole.

        The handle points up and the hole's axis (mug y) lies along the peg, so the mug
        body hangs below the peg.
        """
        peg = self.rack_params.top_peg()
        F = peg_frame(self.rack_params, self.rack_params.pole_radius + 0.62 * peg.length)
        M = frame(
            np.array([0, 0, 1.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.zeros(3)
        )  # mug axes in the peg frame: x up, y along the peg
        hole = np.eye(4)
        hole[:3, 3] = self.hole
        return F @ M @ np.linalg.inv(hole)

    def on_top_peg(self) -> bool:
        """Whether the handle hole is threaded on the top peg (within 2.5 cm of its axis)."""
        peg = self.rack_params.top_peg()
        root = self.rack_pose @ np.array([0.0, 0.0, peg.height, 1.0])
        axis = self.rack_pose[:3, :3] @ peg.axis()
        hole = (self.target_pose() @ np.append(self.hole, 1.0))[:3] - root[:3]
        along = float(hole @ axis)
        off = float(np.linalg.norm(hole - along * axis))
        return 0.0 < along < peg.length + self.rack_params.pole_radius and off < 0.025

    def expert(self, stage: str) -> dict:
        if stage == "pick":
            return {"pose": self.target_pose() @ self.grasp(), "direction": None}
        in_gripper = np.linalg.inv(self.gripper.tcp_pose()) @ self.target_pose()
        if not self.held(self.mug):
            in_gripper = np.linalg.inv(self.grasp())
        return {
            "pose": self.rack_pose @ self.hang_pose() @ np.linalg.inv(in_gripper),
            "direction": None,
        }

    def resting(self):
        return _resting(self.mug, self.layout.target)

    def feasible(self):
        pose = self.expert("pick")["pose"]
        pre = pose.copy()
        pre[:3, 3] -= PRE_DISTANCE * pose[:3, 2]
        return self.path_clear(pose, pre)

    def execute(self, stage: str, pose: np.ndarray, direction: Direction | None) -> dict:
        if stage == "pick":
            return self.pick(pose, self.mug)
        peg_axis = self.rack_pose[:3, :3] @ self.rack_params.top_peg().axis()
        pre = pose.copy()
        pre[:3, 3] += 0.12 * peg_axis
        why = self.insert_and_release(pose, pre, self.mug)
        if why:
            return result(False, why)
        table_top = REGIONS[self.layout.receiver.region].height
        low = lowest_point(self.target_parts, self.target_pose())
        if low < table_top + 0.05:
            return result(False, "fell off: the mug is down on the table or the rack's base")
        if not self.touching(self.mug, self.rack) or not self.on_top_peg():
            return result(False, "fell off: the mug does not hang on the top peg")
        return result(True, "hangs on the top peg")


class PlaneOnShelf(Task):
    """Pick the plane by the middle of its body; put it on the shelf's two supports."""

    name = "plane_on_shelf"

    def __init__(self, scene, layout, gripper, user_mesh=None):
        super().__init__(scene, layout, gripper, user_mesh)
        self.params = {**TRAIN_PLANES, **NEW_PLANES}[layout.instance]
        self.target_parts = (
            load_user_parts(user_mesh, self.params.color) if user_mesh else plane_parts(self.params)
        )
        self.shelf_params = ShelfParams()
        self.shelf_pose = placement_pose(layout.receiver, shelf_parts(self.shelf_params), 0.0)
        self.receiver_pose = self.shelf_pose
        self.shelf = build_actor(
            scene, shelf_parts(self.shelf_params), "shelf", self.shelf_pose, "static"
        )
        self.obstacles.append(Obstacle(layout.receiver.xy, 0.25, self.shelf_pose[2, 3] + 0.33))
        drop = 0.0015 if layout.target.rotation is None else 0.02
        self.plane = build_actor(
            scene,
            self.target_parts,
            "plane",
            placement_pose(layout.target, self.target_parts, drop),
            density=300.0,
        )

    @property
    def target_entity(self):
        return self.plane

    def grasp(self) -> np.ndarray:
        """``G``: from above, just ahead of the wings, closing across the fuselage."""
        p = self.params
        return frame(
            np.array([-1.0, 0, 0]),
            np.array([0, 1.0, 0]),
            np.array([0, 0, -1.0]),
            np.array([p.grasp_x(), 0.0, 0.6 * p.body_height]),
        )

    def goal_pose(self) -> np.ndarray:
        """``H``: the plane on the supports, centred, nose along the shelf's x, 5 mm up."""
        H = np.eye(4)
        H[:3, 3] = [0.0, 0.0, self.shelf_params.support_top() + 0.005]
        return H

    def expert(self, stage: str) -> dict:
        if stage == "pick":
            return {"pose": self.target_pose() @ self.grasp(), "direction": None}
        in_gripper = np.linalg.inv(self.gripper.tcp_pose()) @ self.target_pose()
        if not self.held(self.plane):
            in_gripper = np.linalg.inv(self.grasp())
        return {
            "pose": self.shelf_pose @ self.goal_pose() @ np.linalg.inv(in_gripper),
            "direction": None,
        }

    def resting(self):
        return _resting(self.plane, self.layout.target)

    def feasible(self):
        pose = self.expert("pick")["pose"]
        pre = pose.copy()
        pre[:3, 3] -= PRE_DISTANCE * pose[:3, 2]
        return self.path_clear(pose, pre)

    def execute(self, stage: str, pose: np.ndarray, direction: Direction | None) -> dict:
        if stage == "pick":
            return self.pick(pose, self.plane)
        pre = pose.copy()
        pre[:3, 3] -= 0.15 * self.shelf_pose[:3, 1]  # out of the open front
        why = self.insert_and_release(pose, pre, self.plane)
        if why:
            return result(False, why)
        rel = np.linalg.inv(self.shelf_pose) @ self.target_pose()
        low = lowest_point(self.target_parts, self.target_pose()) - self.shelf_pose[2, 3]
        tilt = np.degrees(np.arccos(np.clip(rel[2, 2], -1, 1)))
        inside = abs(rel[0, 3]) < self.shelf_params.width / 2 and abs(rel[1, 3]) < 0.1
        if low < self.shelf_params.board + 0.01 or not inside:
            return result(False, "fell off: the plane is not on the supports")
        if tilt > 20:
            return result(False, f"fell off: the plane rests tilted by {tilt:.0f} degrees")
        if not self.touching(self.plane, self.shelf):
            return result(False, "fell off: the plane does not rest on the shelf")
        return result(True, "rests on the supports")


class TurnFaucet(Task):
    """Reach the push pose beside the lever tip; push along the opening direction."""

    name = "turn_faucet"

    def __init__(self, scene, layout, gripper, user_mesh=None):
        super().__init__(scene, layout, gripper, user_mesh)
        if user_mesh:
            raise ValueError(
                "turn_faucet: a user mesh cannot be used, the faucet is an "
                "articulation (base and handle) built from FaucetParams"
            )
        self.params = {**TRAIN_FAUCETS, **NEW_FAUCETS}[layout.instance]
        base = faucet_base_parts(self.params)
        self.target_parts = base
        self.base_pose = placement_pose(layout.target, base, 0.0)
        origin = np.array([0.0, 0.0, self.params.joint_height])
        self.faucet = build_revolute(
            scene,
            base,
            faucet_handle_parts(self.params),
            origin,
            self.params.limit,
            "faucet",
            self.base_pose,
        )
        self.joint = self.faucet.get_active_joints()[0]
        self.faucet.set_qpos(np.array([layout.handle_angle]))
        self.start_angle = layout.handle_angle
        self.handle_link = self.faucet.get_links()[1]

    @property
    def target_entity(self):
        return self.faucet.get_links()[0].entity

    def angle(self) -> float:
        """Current handle angle (radians, 0 = closed)."""
        return float(self.faucet.get_qpos()[0])

    def handle_frame(self) -> np.ndarray:
        """World pose of the handle link (origin on the joint axis, lever along x)."""
        return to_matrix(self.handle_link.pose)

    def push_pose(self) -> np.ndarray:
        """TCP beside the lever near its tip, fingers closed, approach down, x = tangent."""
        p = self.params
        gap = p.handle_width / 2 + 0.00875 + 0.004
        z = 0.003 + p.handle_thickness / 2
        local = frame(
            np.array([0, 1.0, 0]),
            np.array([1.0, 0, 0]),
            np.array([0, 0, -1.0]),
            np.array([p.push_radius(), -gap, z]),
        )
        return self.handle_frame() @ local

    def opening_direction(self) -> np.ndarray:
        """Unit tangent of the lever at the push radius for opening (world frame)."""
        return self.handle_frame()[:3, 1].copy()

    def expert(self, stage: str) -> dict:
        if stage == "grasp":
            return {"pose": self.push_pose(), "direction": None}
        return {
            "pose": self.gripper.tcp_pose()
            if self.gripper.tcp_pose()[2, 3] < 2
            else self.push_pose(),
            "direction": self.opening_direction(),
        }

    def feasible(self):
        pose = self.push_pose()
        pre = pose.copy()
        pre[:3, 3] -= PRE_DISTANCE * pose[:3, 2]
        return self.path_clear(pose, pre)

    def meta(self) -> dict:
        return {**super().meta(), "handle_angle": self.angle()}

    def execute(
        self,
        stage: str,
        pose: np.ndarray,
        direction: Direction | None,
        observe: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None,
    ) -> dict:
        g = self.gripper
        if stage == "grasp":
            pre = pose.copy()
            pre[:3, 3] -= PRE_DISTANCE * pose[:3, 2]
            g.teleport(pre, 0.0)
            if g.move_to(pose[:3, 3]) > 0.01:
                return result(False, "collision on approach: the hand could not reach the pose")
            if not self._beside_lever(g.tcp_pose()):
                return result(False, "missed handle: the fingers are not beside the lever")
            return result(True, "at the handle")
        if direction is None:
            raise ValueError("turn_faucet turn: a direction (3,) or a callable is required")
        for _ in range(TURN_MAX_STEPS):
            if callable(direction):
                d = direction(*observe()) if observe is not None else direction(None, None)
            else:
                d = direction
            d = np.asarray(d, dtype=np.float64).reshape(3)
            if not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-9:
                return result(
                    False,
                    f"turn: direction must be a finite non-zero (3,) vector, got {d.tolist()}",
                )
            g.move_to(g.tcp_pose()[:3, 3] + TURN_STEP * d / np.linalg.norm(d), speed=0.1, settle=10)
            if self.angle() - self.start_angle >= TURN_THRESHOLD:
                return result(
                    True, f"turned {np.degrees(self.angle() - self.start_angle):.0f} degrees"
                )
        turned = np.degrees(self.angle() - self.start_angle)
        return result(False, f"not turned: the handle turned {turned:.0f} of the 60 degrees needed")

    def _beside_lever(self, tcp: np.ndarray) -> bool:
        """Whether the TCP is within 2 cm of the lever's side, at the lever's height."""
        local = np.linalg.inv(self.handle_frame()) @ tcp
        x, y, z = local[:3, 3]
        p = self.params
        near_x = -0.005 <= x <= p.handle_length + 0.005
        near_y = abs(y) <= p.handle_width / 2 + 0.02
        near_z = -0.01 <= z <= p.handle_thickness + 0.015
        return bool(near_x and near_y and near_z)


def _jsonable(value):
    """Dataclass fields as JSON-friendly values (tuples to lists, numpy to float)."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _resting(entity: sapien.Entity, place: Placement) -> str | None:
    """Why a settled object is unusable: off its region, still moving."""
    body = physx_body(entity)
    pose = to_matrix(entity.pose)
    if pose[2, 3] < REGIONS[place.region].height - 0.05:
        return "the object fell off its table region"
    if np.linalg.norm(body.get_linear_velocity()) > 0.02:
        return "the object is still moving after settling"
    return None


TASK_CLASSES: dict[str, type[Task]] = {
    "mug_on_rack": MugOnRack,
    "plane_on_shelf": PlaneOnShelf,
    "turn_faucet": TurnFaucet,
}


def instance_names(task: str) -> tuple[list[str], list[str]]:
    """(training, held-out) instance names of a task's target object."""
    sets = {
        "mug_on_rack": (TRAIN_MUGS, NEW_MUGS),
        "plane_on_shelf": (TRAIN_PLANES, NEW_PLANES),
        "turn_faucet": (TRAIN_FAUCETS, NEW_FAUCETS),
    }[task]
    return list(sets[0]), list(sets[1])


def perturb(
    pose: np.ndarray, rng: np.random.Generator, distance: float = 0.0, angle: float = 0.0
) -> np.ndarray:
    """``pose`` moved ``distance`` m in a random direction and turned ``angle`` rad about a
    random axis through its origin (for checking that the success test can fail)."""
    out = pose.copy()
    if distance:
        d = rng.normal(size=3)
        out[:3, 3] += distance * d / np.linalg.norm(d)
    if angle:
        axis = rng.normal(size=3)
        out[:3, :3] = (
            Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).as_matrix() @ pose[:3, :3]
        )
    return out
