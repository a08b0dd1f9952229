"""Turn Faucet: reach the push pose beside the lever, push along the opening direction.

The hand keeps its orientation while it pushes (paper appendix A.5); the direction is
re-read every control step of 1.5 cm. Success: grasp, the hand reached the pose and its
fingers are beside the lever (or any spoke of a cross handle); turn, the handle turned at
least 60 degrees from where it started, within 14 steps.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from riemann.assets import faucet_base_parts, faucet_handle_parts
from riemann.geometry import make_pose, rotation_about_z
from riemann.sim.builder import build_revolute, to_matrix
from riemann.sim.tasks.base import (
    PRE_DISTANCE,
    Direction,
    Task,
    frame,
    placement_pose,
    result,
)
from riemann.sim.tasks.instances import all_instances

TURN_THRESHOLD = np.deg2rad(60.0)
TURN_STEP = 0.015  # metres per control step
TURN_MAX_STEPS = 14
FINGER_HALF_WIDTH = 0.00875
# The closed fingers' clearance from the lever's side at the push pose: a learnt push
# pose is 3-10 mm off, and with less clearance the fingers land on the lever on the way
# down (docs/findings.md, Turn Faucet 2); the turn's first step covers the 1 cm.
PUSH_CLEARANCE = 0.01
BESIDE_LEVER = 0.03  # the grasp succeeds with the TCP within this of the lever's side


class TurnFaucet(Task):
    """Reach the push pose beside the lever tip; push along the opening direction."""

    name = "turn_faucet"
    # 2: the push pose 1 cm beside the lever (4 mm before); 3: beside any spoke of a cross
    # handle succeeds (the lever's alone did), and is the target the errors are taken to
    version = 3
    direction_stages = ("turn",)

    def __init__(self, scene, layout, gripper, user_mesh=None):
        super().__init__(scene, layout, gripper, user_mesh)
        if user_mesh:
            raise ValueError(
                "turn_faucet: a user mesh cannot be used, the faucet is an "
                "articulation (base and handle) built from FaucetParams"
            )
        self.params = all_instances(self.name)[layout.instance]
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

    def target_ids(self) -> set[int]:
        return {li.entity.per_scene_id for li in self.faucet.get_links()}

    def angle(self) -> float:
        """Current handle angle (radians, 0 = closed)."""
        return float(self.faucet.get_qpos()[0])

    def handle_frame(self) -> np.ndarray:
        """World pose of the handle link (origin on the joint axis, lever along x)."""
        return to_matrix(self.handle_link.pose)

    def spoke_frames(self) -> list[np.ndarray]:
        """World frames of the lever or of each spoke (origin on the joint axis, the spoke
        along x), the lever's or the first spoke's first."""
        spokes = make_pose(rotation_about_z(self.params.spoke_angles()), torch.zeros(3)).numpy()
        return [self.handle_frame() @ spoke for spoke in spokes]

    def _push_local(self) -> np.ndarray:
        """The push pose in a spoke's frame: TCP beside the spoke near its tip, fingers
        closed, approach down, x = tangent."""
        p = self.params
        gap = p.handle_width / 2 + FINGER_HALF_WIDTH + PUSH_CLEARANCE
        z = 0.003 + p.handle_thickness / 2
        return frame(
            np.array([0, 1.0, 0]),
            np.array([1.0, 0, 0]),
            np.array([0, 0, -1.0]),
            np.array([p.push_radius(), -gap, z]),
        )

    def push_poses(self) -> list[np.ndarray]:
        """The push pose beside each spoke (:meth:`_push_local`). The expert takes the first."""
        local = self._push_local()
        return [spoke @ local for spoke in self.spoke_frames()]

    def push_pose(self) -> np.ndarray:
        """The expert's push pose: beside the lever, or the cross's first spoke."""
        return self.push_poses()[0]

    def expert_direction(self) -> np.ndarray:
        """Unit tangent for opening of the spoke the hand is nearest (world frame)."""
        tcp = self.gripper.tcp_pose()[:3, 3]
        spokes, local = self.spoke_frames(), self._push_local()
        nearest = int(np.argmin([np.linalg.norm((s @ local)[:3, 3] - tcp) for s in spokes]))
        return spokes[nearest][:3, 1].copy()

    def expert(self, stage: str) -> dict:
        if stage == "grasp":
            return {"pose": self.push_pose(), "direction": None, "equivalent": self.push_poses()}
        tcp = self.gripper.tcp_pose()
        return {
            "pose": tcp if tcp[2, 3] < 2 else self.push_pose(),
            "direction": self.expert_direction(),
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
        """Whether the TCP is within ``BESIDE_LEVER`` of the side of the lever (or of a
        spoke), at its height."""
        p = self.params
        for spoke in self.spoke_frames():
            x, y, z = (np.linalg.inv(spoke) @ tcp)[:3, 3]
            near_x = -0.005 <= x <= p.handle_length + 0.005
            near_y = abs(y) <= p.handle_width / 2 + BESIDE_LEVER
            near_z = -0.01 <= z <= p.handle_thickness + 0.015
            if near_x and near_y and near_z:
                return True
        return False
