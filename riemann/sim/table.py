"""The ring table of paper appendix A.5: geometry and where things can stand on it.

The table is a ring (the robot stands in its hole at the world origin) of outer radius
0.75 m. Its top is split into three regions at different heights, 0.1 m apart, so that a
rigid motion between regions is a true SE(3) change of the scene:

* ``semicircle`` (y > 0) at z = 0.0,
* ``quarter_left`` (x < 0, y < 0) at z = 0.1,
* ``quarter_right`` (x > 0, y < 0) at z = -0.1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from riemann.assets.parts import convex_part, cylinder_part

OUTER_RADIUS = 0.75
INNER_RADIUS = 0.25
THICKNESS = 0.02
PEDESTAL_RADIUS = 0.11
PEDESTAL_BOTTOM = -0.12


@dataclass(frozen=True)
class Region:
    """A sector of the table top: angles (radians, counter-clockwise from +x) and height."""

    name: str
    start: float
    stop: float
    height: float

    def contains_angle(self, angle: np.ndarray) -> np.ndarray:
        """Whether the polar angles ``angle`` lie in this sector."""
        a = np.mod(np.asarray(angle) - self.start, 2 * np.pi)
        return a < (self.stop - self.start)


REGIONS: dict[str, Region] = {
    "semicircle": Region("semicircle", 0.0, np.pi, 0.0),
    "quarter_left": Region("quarter_left", np.pi, 1.5 * np.pi, 0.1),
    "quarter_right": Region("quarter_right", 1.5 * np.pi, 2 * np.pi, -0.1),
}


def region_at(xy: np.ndarray) -> list[Region | None]:
    """The region under each point of ``xy`` (M, 2), None off the table."""
    xy = np.atleast_2d(xy)
    r = np.linalg.norm(xy, axis=1)
    ang = np.arctan2(xy[:, 1], xy[:, 0])
    out: list[Region | None] = []
    for i in range(len(xy)):
        if not INNER_RADIUS <= r[i] <= OUTER_RADIUS:
            out.append(None)
            continue
        out.append(next(reg for reg in REGIONS.values() if reg.contains_angle(ang[i])))
    return out


def height_at(xy: np.ndarray) -> np.ndarray:
    """Height of the solid top under each point of ``xy`` (M, 2); -inf where there is none.

    The robot's pedestal counts, at z = 0.
    """
    xy = np.atleast_2d(xy)
    h = np.array([-np.inf if reg is None else reg.height for reg in region_at(xy)])
    h[np.linalg.norm(xy, axis=1) <= PEDESTAL_RADIUS] = 0.0
    return h


def sample_in_region(
    rng: np.random.Generator,
    region: Region,
    margin: float,
    r_min: float = 0.36,
    r_max: float = 0.62,
) -> np.ndarray:
    """A uniform point (by area) in ``region``, ``margin`` metres from its straight edges.

    The margin is measured as an arc length at the sampled radius, so a footprint of that
    radius does not hang over the step to the next region.
    """
    r = np.sqrt(rng.uniform(r_min**2, r_max**2))
    pad = margin / r
    a = rng.uniform(region.start + pad, region.stop - pad)
    return np.array([r * np.cos(a), r * np.sin(a)])


TABLE_COLOR = (0.78, 0.68, 0.52)
PEDESTAL_COLOR = (0.3, 0.3, 0.32)


def table_parts(wedge_angle: float = np.deg2rad(15.0)) -> list[trimesh.Trimesh]:
    """Convex parts of the table top (sector wedges at each region's height) and pedestal.

    A narrow pedestal in the ring's hole carries the robot's base at z = 0; the rest of
    the hole is empty, so a hand or a held object may pass over it.
    """
    parts = []
    for reg in REGIONS.values():
        n = int(np.ceil((reg.stop - reg.start) / wedge_angle))
        edges = np.linspace(reg.start, reg.stop, n + 1)
        for a0, a1 in zip(edges[:-1], edges[1:], strict=True):
            pts = [
                [r * np.cos(a), r * np.sin(a), z]
                for r in (INNER_RADIUS, OUTER_RADIUS)
                for a in (a0, a1)
                for z in (reg.height - THICKNESS, reg.height)
            ]
            parts.append(convex_part(np.array(pts), TABLE_COLOR))
    parts.append(cylinder_part(PEDESTAL_RADIUS, PEDESTAL_BOTTOM, 0.0, PEDESTAL_COLOR, n=32))
    return parts


def on_table(xyz: np.ndarray, tolerance: float = 0.004) -> np.ndarray:
    """Whether each point of ``xyz`` (M, 3) lies on the table: its slab (top, edges and
    the steps between regions) or the robot's pedestal.

    Pure geometry of the known, static table (no renderer segmentation), so a real
    set-up can do the same with its measured table model.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    r = np.linalg.norm(xyz[:, :2], axis=1)
    angle = np.arctan2(xyz[:, 1], xyz[:, 0])
    z = xyz[:, 2]
    pad = tolerance / np.maximum(r, 1e-6)  # the steps' faces lie on the sector edges
    on = np.zeros(len(xyz), dtype=bool)
    for reg in REGIONS.values():
        a = np.mod(angle - reg.start + pad, 2 * np.pi)
        in_sector = a <= (reg.stop - reg.start) + 2 * pad
        on |= in_sector & (z <= reg.height + tolerance) & (z >= reg.height - THICKNESS - tolerance)
    ring = (r >= INNER_RADIUS - tolerance) & (r <= OUTER_RADIUS + tolerance)
    pedestal = (
        (r <= PEDESTAL_RADIUS + tolerance) & (z <= tolerance) & (z >= PEDESTAL_BOTTOM - tolerance)
    )
    return (ring & on) | pedestal
