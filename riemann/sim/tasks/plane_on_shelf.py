"""Plane on Shelf: pick the plane by the middle of its body, put it on the shelf's supports.

Success: pick, as for the mug; place, 2 s after release the plane rests on the shelf,
level within 20 degrees, inside the supports' span, with its lowest point above the
bottom board (which it must not touch).

A user's plane mesh (``make(..., user_mesh=...)``) replaces the geometry only: the grasp
and the goal still come from the drawn instance's parameters (the grasp over its centre of
mass, the goal on the supports), so the mesh must follow the plane frame of
:mod:`riemann.assets.plane` with similar proportions.
"""

from __future__ import annotations

import numpy as np

from riemann.assets import ShelfParams, load_user_parts, plane_parts, shelf_parts
from riemann.sim.tasks.base import PickAndPlace, frame, lowest_point, result
from riemann.sim.tasks.instances import all_instances

BACK_OFF = 0.04  # after release, up along the approach axis: the fingertips clear the body
# The TCP's height on the fuselage, in body heights: the middle of the window in which the
# expert's pick and place succeed (measured over the wing roots: 1.0-2.5 cm of a 4 cm body;
# lower, the fingertips land on the wings; higher, the pads close on the upper chamfer and
# the plane slides out in the carry). At 0.6 a grasp 3 mm too high already failed.
GRASP_HEIGHT = 0.42
# The goal's height above the support rails. The place slides the plane in through the
# open front, over the front rail, so the plane must come in at least this high. At 5 mm
# (version 3) an expert place 5 mm low failed 7 of 10 times, and a trained pick that holds
# the fuselage 2-7 mm higher than the expert's (a good grasp: 49 of 50 picks lift) left the
# plane that much lower in the hand than any place demonstration had it. At 15 mm the
# expert's place succeeds 10 of 10 from 12 mm low to 10 mm high (T seeds 100000+), and the
# release drop does not tilt it off.
GOAL_CLEARANCE = 0.015


class PlaneOnShelf(PickAndPlace):
    """Pick the plane by the middle of its body; put it on the shelf's two supports."""

    name = "plane_on_shelf"
    # 2: the grasp over the centre of mass (it pivoted 4.5 cm ahead of it); 3: lower on
    # the body, in the middle of its tolerance (GRASP_HEIGHT); 4: the goal 15 mm above the
    # rails, not 5 (GOAL_CLEARANCE)
    version = 4

    def __init__(self, scene, layout, gripper, user_mesh=None):
        super().__init__(scene, layout, gripper, user_mesh)
        self.params = all_instances(self.name)[layout.instance]
        self.target_parts = (
            load_user_parts(user_mesh, self.params.color) if user_mesh else plane_parts(self.params)
        )
        self.shelf_params = ShelfParams()
        sp = self.shelf_params
        self.shelf = self.receiver = self.place_receiver(
            shelf_parts(sp),
            "shelf",
            float(np.hypot(sp.width, sp.depth)) / 2 + 0.01,
            sp.height + 0.01,
        )
        self.shelf_pose = self.receiver_pose
        self.plane = self.place_target("plane", density=300.0)

    @property
    def target_entity(self):
        return self.plane

    def grasp(self) -> np.ndarray:
        """``G``: from above, over the centre of mass, closing across the fuselage."""
        p = self.params
        return frame(
            np.array([-1.0, 0, 0]),
            np.array([0, 1.0, 0]),
            np.array([0, 0, -1.0]),
            np.array([p.grasp_x(), 0.0, GRASP_HEIGHT * p.body_height]),
        )

    def goal_pose(self) -> np.ndarray:
        """``H``: the plane over the supports, centred, nose along the shelf's x, released
        ``GOAL_CLEARANCE`` above them."""
        H = np.eye(4)
        H[:3, 3] = [0.0, 0.0, self.shelf_params.support_top() + GOAL_CLEARANCE]
        return H

    def place(self, pose: np.ndarray) -> dict:
        pre = pose.copy()
        pre[:3, 3] -= 0.15 * self.shelf_pose[:3, 1]  # out of the open front
        # Back off only as far as clears the fuselage: the top board is close above.
        why = self.insert_and_release(pose, pre, self.plane, back_off=BACK_OFF)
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
