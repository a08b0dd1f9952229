"""Receivers: the mug rack with pegs and the box-shaped shelf with supports.

Rack frame: origin at the centre of the base's bottom, z up; the highest peg (the goal of
Mug on Rack) points along +x, tilted upwards. Shelf frame: origin at the centre of the
bottom board's underside, z up, the open side facing -y; the two supports run along x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from riemann.assets.parts import Color, box_part, cylinder_part, rod_part


@dataclass(frozen=True)
class Peg:
    """One peg: root height on the pole, azimuth about z, length, radius, upward tilt."""

    height: float
    azimuth: float
    length: float = 0.14
    radius: float = 0.007
    tilt: float = np.deg2rad(20.0)

    def axis(self) -> np.ndarray:
        """Unit vector from the peg's root to its tip, in the rack frame."""
        c = np.cos(self.tilt)
        return np.array([c * np.cos(self.azimuth), c * np.sin(self.azimuth), np.sin(self.tilt)])


@dataclass(frozen=True)
class RackParams:
    """A pole on a square base with pegs; the paper's rack is 67 cm high."""

    name: str = "rack"
    height: float = 0.67
    base_size: float = 0.22
    base_thickness: float = 0.025
    pole_radius: float = 0.016
    pegs: tuple[Peg, ...] = (
        Peg(height=0.6, azimuth=0.0),
        Peg(height=0.45, azimuth=np.pi, length=0.11),
        Peg(height=0.32, azimuth=np.pi / 2, length=0.11),
    )
    color: Color = (0.55, 0.38, 0.22)

    def top_peg(self) -> Peg:
        """The highest peg: the one the mug must hang on."""
        return max(self.pegs, key=lambda p: p.height)


def rack_parts(p: RackParams) -> list[trimesh.Trimesh]:
    """Base plate, pole and peg rods of the rack as convex parts."""
    parts = [
        box_part(
            (p.base_size, p.base_size, p.base_thickness), (0, 0, p.base_thickness / 2), p.color
        ),
        cylinder_part(p.pole_radius, p.base_thickness - 1e-3, p.height, p.color),
    ]
    for peg in p.pegs:
        root = np.array([0.0, 0.0, peg.height]) + 0.5 * p.pole_radius * peg.axis()
        tip = root + (peg.length + 0.5 * p.pole_radius) * peg.axis()
        parts.append(rod_part(root, tip, peg.radius, p.color))
    return parts


def peg_frame(p: RackParams, along: float) -> np.ndarray:
    """4x4 frame on the top peg's axis, ``along`` metres from the pole's centre line.

    x is the peg axis (root to tip), y horizontal, z perpendicular to the peg and upwards.
    """
    peg = p.top_peg()
    x = peg.axis()
    y = np.cross([0.0, 0.0, 1.0], x)
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, np.cross(x, y)], axis=1)
    T[:3, 3] = np.array([0.0, 0.0, peg.height]) + along * x
    return T


@dataclass(frozen=True)
class ShelfParams:
    """An open-front box shelf with two support rails on its bottom board.

    Sized for the 21-22 cm long, 20-21 cm span planes with about 1.5 cm to spare along x
    and y, and room above for the hand that puts the plane down (its top stays below the
    top board while it backs off): a bigger box only takes points from the plane in the
    sampled cloud (see :mod:`riemann.sim.cameras`).
    """

    name: str = "shelf"
    width: float = 0.3  # along x
    depth: float = 0.25  # along y
    height: float = 0.25  # outer height
    board: float = 0.016
    support_offset: float = 0.05  # rail centres at y = +-offset: under the wings, below the CoM
    support_width: float = 0.016
    support_height: float = 0.025
    support_length: float = 0.26
    color: Color = (0.82, 0.78, 0.7)
    support_color: Color = (0.35, 0.35, 0.4)

    def support_top(self) -> float:
        """Height of the rails' top faces in the shelf frame."""
        return self.board + self.support_height


def shelf_parts(p: ShelfParams) -> list[trimesh.Trimesh]:
    """Bottom, top, back and side boards plus the two support rails."""
    w, d, h, b = p.width, p.depth, p.height, p.board
    parts = [
        box_part((w, d, b), (0, 0, b / 2), p.color),
        box_part((w, d, b), (0, 0, h - b / 2), p.color),
        box_part((w, b, h - 2 * b), (0, d / 2 - b / 2, h / 2), p.color),
        box_part((b, d - b, h - 2 * b), (-w / 2 + b / 2, -b / 2, h / 2), p.color),
        box_part((b, d - b, h - 2 * b), (w / 2 - b / 2, -b / 2, h / 2), p.color),
    ]
    for sign in (-1, 1):
        parts.append(
            box_part(
                (p.support_length, p.support_width, p.support_height),
                (0, sign * p.support_offset, b + p.support_height / 2),
                p.support_color,
            )
        )
    return parts
