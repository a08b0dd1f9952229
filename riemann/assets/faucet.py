"""Procedural faucets: a fixed base with a spout and a handle on a revolute joint.

Faucet frame: origin at the centre of the base's bottom, z up, the spout along +x. The
handle turns about a vertical axis through ``(0, 0, joint_height)``; in the handle's own
frame (origin on that axis) the lever, or the first spoke, points along +x at angle 0,
and opening turns it counter-clockwise (positive angle about +z).

Two designs: ``lever`` (one long lever, like ManiSkill's faucet 5004 used for T) and
``cross`` (a hub with four spokes, for NI).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import trimesh

from riemann.assets.parts import Color, box_part, cylinder_part, rod_part
from riemann.geometry import rotation_about_z

Design = Literal["lever", "cross"]


@dataclass(frozen=True)
class FaucetParams:
    """One faucet. ``limit`` is the handle's joint range in radians, from 0."""

    name: str
    design: Design = "lever"
    body_radius: float = 0.035
    body_height: float = 0.16
    spout_reach: float = 0.13
    spout_radius: float = 0.012
    handle_length: float = 0.11
    handle_width: float = 0.022
    handle_thickness: float = 0.02
    hub_radius: float = 0.024
    limit: float = np.deg2rad(120.0)
    color: Color = (0.75, 0.76, 0.8)
    handle_color: Color = (0.85, 0.2, 0.15)

    def __post_init__(self) -> None:
        if self.design not in ("lever", "cross"):
            raise ValueError(f"faucet {self.name!r}: design must be lever or cross")

    @property
    def joint_height(self) -> float:
        """Height of the hub's underside, where the handle joint sits."""
        return self.body_height + 0.006

    def spoke_angles(self) -> tuple[float, ...]:
        """Angles about the joint axis of the lever (one) or of the cross's four spokes, in
        the handle's frame: pushing any of them turns the handle alike."""
        return (0.0,) if self.design == "lever" else (0.0, np.pi / 2, np.pi, 3 * np.pi / 2)

    def push_radius(self) -> float:
        """Distance from the joint axis at which the gripper pushes the lever."""
        return 0.8 * self.handle_length


def faucet_base_parts(p: FaucetParams) -> list[trimesh.Trimesh]:
    """Foot, body, and the spout (rising then reaching out and down) in the faucet frame."""
    top = p.body_height
    rise = np.array([0.0, 0.0, 0.55 * top])
    out = np.array([p.spout_reach, 0.0, 0.65 * top])
    down = out + np.array([0.01, 0.0, -0.04])
    return [
        cylinder_part(p.body_radius * 1.6, 0.0, 0.012, p.color),
        cylinder_part(p.body_radius, 0.011, top, p.color),
        rod_part(rise, out, p.spout_radius, p.color),
        rod_part(out - np.array([0.004, 0, 0]), down, p.spout_radius, p.color),
    ]


def faucet_handle_parts(p: FaucetParams) -> list[trimesh.Trimesh]:
    """The handle's convex parts in its own frame (origin on the joint axis)."""
    t = p.handle_thickness
    parts = [cylinder_part(p.hub_radius, 0.0, t + 0.006, p.handle_color)]
    for a in p.spoke_angles():
        rot = rotation_about_z(a).numpy()
        center = rot @ np.array([p.handle_length / 2, 0.0, 0.003 + t / 2])
        parts.append(
            box_part((p.handle_length, p.handle_width, t), center, p.handle_color, rotation=rot)
        )
    return parts


TRAIN_FAUCETS: dict[str, FaucetParams] = {"lever": FaucetParams(name="lever")}

NEW_FAUCETS: dict[str, FaucetParams] = {
    "cross": FaucetParams(
        name="cross",
        design="cross",
        handle_length=0.075,
        handle_width=0.018,
        body_height=0.14,
        spout_reach=0.12,
        color=(0.85, 0.8, 0.55),
        handle_color=(0.2, 0.45, 0.85),
    ),
    "long_lever": FaucetParams(
        name="long_lever",
        handle_length=0.13,
        body_radius=0.03,
        body_height=0.18,
        handle_color=(0.15, 0.15, 0.18),
    ),
}
