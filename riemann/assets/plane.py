"""Procedural plane models: fuselage, low wings, tailplane and fin as convex parts.

Plane frame: origin at the middle of the fuselage's flat underside, x towards the nose,
z up (the fin points up), wings along y. The wings' undersides are flush with the
fuselage's, so a plane stands flat on its belly and wings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from riemann.assets.parts import Color, convex_part, sample_surface


@dataclass(frozen=True)
class PlaneParams:
    """One plane model; the paper's is about 20 cm long.

    Body and wings are a little chunky for a toy plane (4.2 x 4 cm fuselage, 7 cm chord),
    so that the plane keeps enough visible area, hence points, in the sampled cloud next
    to the shelf (see :mod:`riemann.sim.cameras`).
    """

    name: str
    length: float = 0.22
    body_width: float = 0.042
    body_height: float = 0.04
    nose: float = 0.035
    tail_cone: float = 0.06
    span: float = 0.2
    chord: float = 0.07
    wing_x: float = -0.022  # wing centre along x
    wing_thickness: float = 0.01
    sweep: float = 0.02  # tip set back along -x
    tail_span: float = 0.085
    tail_chord: float = 0.03
    fin_height: float = 0.045
    color: Color = (0.55, 0.56, 0.58)
    accent: Color = (0.3, 0.3, 0.33)

    def __post_init__(self) -> None:
        if self.nose + self.tail_cone >= self.length:
            raise ValueError(f"plane {self.name!r}: nose + tail cone longer than the plane")
        if self.span / 2 <= self.body_width:
            raise ValueError(f"plane {self.name!r}: span must exceed the fuselage width")

    def grasp_x(self) -> float:
        """Where the gripper takes the body: over the centre of mass (the parts are of one
        density), so that the plane hangs level between the fingers. Taken 4.5 cm ahead of
        it, just ahead of the wings, the plane pivoted in the grasp by up to 45 degrees
        (8 of 15 training demos): the place target, which undoes the grasp as it really is,
        then moved with something the policy's view of the shelf does not contain."""
        parts = plane_parts(self)
        volume = sum(part.volume for part in parts)
        return float(sum(part.volume * part.center_mass[0] for part in parts) / volume)


def _octagon(x: float, width: float, height: float, z0: float) -> np.ndarray:
    """Octagonal cross-section at ``x`` with a flat bottom at ``z0``: (8, 3)."""
    a, b = width / 2, height / 2
    ys = np.array([-0.41, 0.41, 1, 1, 0.41, -0.41, -1, -1]) * a
    zs = np.array([-1, -1, -0.41, 0.41, 1, 1, 0.41, -0.41]) * b + b + z0
    return np.stack([np.full(8, x), ys, zs], axis=1)


def _wing(
    x_root: float,
    chord: float,
    thickness: float,
    z0: float,
    y0: float,
    y1: float,
    sweep: float,
    taper: float,
    color: Color,
) -> trimesh.Trimesh:
    """One convex wing panel from span position ``y0`` to ``y1`` (trapezoid prism)."""
    pts = []
    for y, c, dx in ((y0, chord, 0.0), (y1, chord * taper, -sweep)):
        for x in (x_root + dx - c / 2, x_root + dx + c / 2):
            for z in (z0, z0 + thickness):
                pts.append([x, y, z])
    return convex_part(np.array(pts), color)


def plane_parts(p: PlaneParams) -> list[trimesh.Trimesh]:
    """Fuselage (body, nose, tail cone), two wings, two tailplane halves and the fin."""
    half = p.length / 2
    x_body0, x_body1 = -half + p.tail_cone, half - p.nose
    w, h = p.body_width, p.body_height
    body = convex_part(
        np.concatenate([_octagon(x_body0, w, h, 0), _octagon(x_body1, w, h, 0)]), p.color
    )
    nose = convex_part(
        np.concatenate([_octagon(x_body1, w, h, 0), _octagon(half, 0.3 * w, 0.35 * h, 0.3 * h)]),
        p.accent,
    )
    tail_z = 0.45 * h
    tail = convex_part(
        np.concatenate([_octagon(x_body0, w, h, 0), _octagon(-half, 0.35 * w, 0.4 * h, tail_z)]),
        p.color,
    )
    wings = [
        _wing(
            p.wing_x,
            p.chord,
            p.wing_thickness,
            0.0,
            s * w * 0.3,
            s * p.span / 2,
            p.sweep,
            0.6,
            p.color,
        )
        for s in (-1, 1)
    ]
    tail_x = -half + p.tail_chord / 2 + 0.004
    tail_top = tail_z + 0.4 * h
    stabilisers = [
        _wing(
            tail_x,
            p.tail_chord,
            0.005,
            tail_top - 0.006,
            s * 0.004,
            s * p.tail_span / 2,
            0.01,
            0.6,
            p.accent,
        )
        for s in (-1, 1)
    ]
    fin = convex_part(
        np.array(
            [
                [tail_x - p.tail_chord / 2, sy, z]
                for sy in (-0.003, 0.003)
                for z in (tail_top - 0.01, tail_top + p.fin_height)
            ]
            + [[tail_x + p.tail_chord / 2 + 0.012, sy, tail_top - 0.01] for sy in (-0.003, 0.003)]
        ),
        p.accent,
    )
    return [body, nose, tail, *wings, *stabilisers, fin]


def plane_surface(p: PlaneParams, n: int = 2048, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points and colours on the plane's outer surface, in the plane frame."""
    return sample_surface(plane_parts(p), n, seed)


TRAIN_PLANES: dict[str, PlaneParams] = {"grey": PlaneParams(name="grey")}

NEW_PLANES: dict[str, PlaneParams] = {
    "blue": PlaneParams(
        name="blue",
        span=0.21,
        chord=0.065,
        sweep=0.035,
        nose=0.045,
        fin_height=0.05,
        color=(0.2, 0.35, 0.8),
        accent=(0.9, 0.9, 0.92),
    ),
    "orange_straight": PlaneParams(
        name="orange_straight",
        length=0.21,
        span=0.2,
        chord=0.075,
        sweep=0.0,
        tail_span=0.09,
        color=(0.9, 0.5, 0.15),
        accent=(0.25, 0.2, 0.2),
    ),
}
