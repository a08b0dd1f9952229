"""What the three tasks share: execution primitives, feasibility, outcome checks.

Execution: the floating hand is put at a pre-pose and moves in a straight line to the
commanded pose. For pick and grasp the pre-pose is 10 cm back along the approach axis;
for place it is the goal shifted along the receiver's insertion axis (out along the peg
for the rack, out of the open front for the shelf), since a handle slides onto a peg along
the peg, not along the hand's approach axis.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import sapien
import trimesh

from riemann.assets import distractor_parts
from riemann.sim.builder import build_actor, physx_body, to_matrix, to_sapien
from riemann.sim.robot import FINGER_CLOSED_TARGET, FINGER_OPEN, FloatingGripper
from riemann.sim.settings import STAGES, Layout, Placement
from riemann.sim.table import REGIONS, height_at

PRE_DISTANCE = 0.1
LIFT = 0.15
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
    """Common machinery: objects, the gripper, contacts, the feasibility test.

    A task declares its ``stages`` (from :data:`~riemann.sim.settings.STAGES`) and the
    ``direction_stages`` among them, which execute a motion along a direction that is
    re-read from a fresh observation at every control step (a closed loop), and the
    stages that start with an object in the hand (``holds``: stage -> the stage that
    grasped it). Its
    ``version`` goes up with every change that moves the expert's targets; demonstrations
    record it, so that cached ones of another version are made again
    (:func:`riemann.sim.recording.generate`).
    """

    name: str = ""
    version: int = 1
    direction_stages: tuple[str, ...] = ()
    holds: dict[str, str] = {}  # stage -> the earlier stage whose grasp it starts with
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

    # -- building ----------------------------------------------------------------------
    def place_receiver(
        self, parts: list[trimesh.Trimesh], name: str, clearance: float, height: float
    ) -> sapien.Entity:
        """The static receiver (rack, shelf) in the layout's receiver region; the column
        of ``clearance`` radius and ``height`` above its base is kept free of approaches."""
        self.receiver_pose = placement_pose(self.layout.receiver, parts, 0.0)
        actor = build_actor(self.scene, parts, name, self.receiver_pose, "static")
        self.obstacles.append(
            Obstacle(self.layout.receiver.xy, clearance, self.receiver_pose[2, 3] + height)
        )
        return actor

    def place_target(self, name: str, density: float) -> sapien.Entity:
        """Drop ``target_parts`` at the layout's target placement: just above its rest
        pose when upright, from 2 cm when arbitrarily rotated (then physics settles it)."""
        drop = 0.0015 if self.layout.target.rotation is None else 0.02
        pose = placement_pose(self.layout.target, self.target_parts, drop)
        return build_actor(self.scene, self.target_parts, name, pose, density=density)

    # -- state -------------------------------------------------------------------------
    @property
    def target_entity(self) -> sapien.Entity:
        raise NotImplementedError

    def target_pose(self) -> np.ndarray:
        """World pose of the target object (the faucet's base for Turn Faucet)."""
        return to_matrix(self.target_entity.pose)

    def target_ids(self) -> set[int]:
        """Renderer ids of every entity that belongs to the target object."""
        return {self.target_entity.per_scene_id}

    def expert(self, stage: str) -> dict:
        """The expert's target for ``stage`` now: ``{"pose": (4, 4), "direction": (3,) | None}``."""
        raise NotImplementedError

    def expert_direction(self) -> np.ndarray:
        """The expert's direction now, for a stage in ``direction_stages``."""
        raise ValueError(f"{self.name} has no direction stage")

    def execute(
        self,
        stage: str,
        pose: np.ndarray,
        direction: Direction | None,
        observe: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None,
    ) -> dict:
        """Execute ``stage`` in physics; ``observe`` serves a closed-loop ``direction``."""
        raise NotImplementedError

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
            "instance_params": jsonable(asdict(self.params)),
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
        body.set_entity_pose(to_sapien(tcp @ rel))
        body.set_linear_velocity([0, 0, 0])
        body.set_angular_velocity([0, 0, 0])
        self.gripper.step(20)

    def insert_and_release(
        self, pose: np.ndarray, pre: np.ndarray, target: sapien.Entity, back_off: float = 0.08
    ) -> str | None:
        """Carry to ``pre``, move to ``pose``, open, back off ``back_off`` metres along
        the approach axis; why it failed, or None."""
        g = self.gripper
        if not self.held(target):
            return "the object is not in the gripper (the pick failed or it slipped out)"
        self.carry_to(pre, target)
        if g.move_to(pose[:3, 3], speed=0.15) > 0.015:
            return "collision on approach: the held object was blocked before the goal"
        g.set_fingers(FINGER_OPEN, 60)
        g.move_to(g.tcp_pose()[:3, 3] - back_off * pose[:3, 2])
        g.park()
        g.step(SETTLE_STEPS)
        return None


class PickAndPlace(Task):
    """A task of two stages: pick the target object, place it on the receiver.

    Subclasses give the grasp ``G`` (:meth:`grasp`, TCP in the object frame), the goal
    ``H`` (:meth:`goal_pose`, the object in the receiver frame) and the physics check of a
    placement (:meth:`place`); the expert's targets, the feasibility test and the pick are
    shared.
    """

    receiver: sapien.Entity
    holds = {"place": "pick"}  # the place starts with the picked object in the hand

    def grasp(self) -> np.ndarray:
        raise NotImplementedError

    def goal_pose(self) -> np.ndarray:
        raise NotImplementedError

    def place(self, pose: np.ndarray) -> dict:
        """Carry the held object to ``pose``, release it, check where it came to rest."""
        raise NotImplementedError

    def expert(self, stage: str) -> dict:
        if stage == "pick":
            return {"pose": self.target_pose() @ self.grasp(), "direction": None}
        in_gripper = np.linalg.inv(self.gripper.tcp_pose()) @ self.target_pose()
        if not self.held(self.target_entity):
            in_gripper = np.linalg.inv(self.grasp())
        return {
            "pose": self.receiver_pose @ self.goal_pose() @ np.linalg.inv(in_gripper),
            "direction": None,
        }

    def resting(self) -> str | None:
        return resting_check(self.target_entity, self.layout.target)

    def feasible(self) -> str | None:
        pose = self.expert("pick")["pose"]
        pre = pose.copy()
        pre[:3, 3] -= PRE_DISTANCE * pose[:3, 2]
        return self.path_clear(pose, pre)

    def execute(self, stage, pose, direction=None, observe=None) -> dict:
        if stage == "pick":
            return self.pick(pose, self.target_entity)
        return self.place(pose)


def jsonable(value):
    """Dataclass fields as JSON-friendly values (tuples to lists, numpy to float)."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def resting_check(entity: sapien.Entity, place: Placement) -> str | None:
    """Why a settled object is unusable: off its region, still moving."""
    body = physx_body(entity)
    pose = to_matrix(entity.pose)
    if pose[2, 3] < REGIONS[place.region].height - 0.05:
        return "the object fell off its table region"
    if np.linalg.norm(body.get_linear_velocity()) > 0.02:
        return "the object is still moving after settling"
    return None
