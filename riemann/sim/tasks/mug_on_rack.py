"""Mug on Rack: pick the mug by its rim, hang it by its handle on the rack's top peg.

Success: pick, the mug rose at least 10 cm with the hand that lifted it by 15 cm; place,
2 s after release the mug's handle hole is threaded on the top peg, the mug touches the
rack and its lowest point is more than 5 cm above the table (off the rack's base).

The rim grasp and the handle hole are measured on the mug's geometry
(:func:`riemann.assets.mug.mug_keypoints`), so a user's mug mesh in the canonical mug
frame gets targets that fit it.
"""

from __future__ import annotations

import numpy as np

from riemann.assets import (
    MeshFileError,
    RackParams,
    load_user_parts,
    mug_parts,
    peg_frame,
    rack_parts,
)
from riemann.assets.mug import mug_keypoints
from riemann.sim.table import REGIONS
from riemann.sim.tasks.base import PickAndPlace, frame, lowest_point, result
from riemann.sim.tasks.instances import all_instances


class MugOnRack(PickAndPlace):
    """Pick the mug by its rim (opposite the handle); hang it by the handle on the top peg."""

    name = "mug_on_rack"

    def __init__(self, scene, layout, gripper, user_mesh=None):
        super().__init__(scene, layout, gripper, user_mesh)
        self.params = all_instances(self.name)[layout.instance]
        self.target_parts = (
            load_user_parts(user_mesh, self.params.color) if user_mesh else mug_parts(self.params)
        )
        self.rack_params = RackParams()
        self.rack = self.receiver = self.place_receiver(
            rack_parts(self.rack_params), "rack", 0.17, 0.7
        )
        self.rack_pose = self.receiver_pose
        try:
            self.rim, self.hole = mug_keypoints(self.target_parts)
        except ValueError as e:  # a user's mesh that is not a mug in the canonical frame
            raise MeshFileError(f"{user_mesh}: {e} (the mug frame: riemann.assets.mug)") from e
        self.mug = self.place_target("mug", density=400.0)

    @property
    def target_entity(self):
        return self.mug

    def grasp(self) -> np.ndarray:
        """``G``: the TCP in the mug frame, approaching the rim from above, closing radially."""
        return frame(np.array([0, 1.0, 0]), np.array([1.0, 0, 0]), np.array([0, 0, -1.0]), self.rim)

    def goal_pose(self) -> np.ndarray:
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

    def place(self, pose: np.ndarray) -> dict:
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
