"""Procedural mugs: a parameter family, the named instances, and their convex parts.

Canonical mug frame (every mug, and a user's mug mesh, must use it): origin at the centre
of the bottom, z up along the axis, the handle on the +x side with its loop in the xz
plane, so the handle hole opens along y. Lengths in metres.

The instances are parameter sets, not files: ``TRAIN_MUGS`` (setting T, the paper's blue
mug of about 17 cm), ``NEW_MUGS`` (setting NI, held out; the first is the paper's red
patterned mug of about 19 cm height and 10 cm base) and ``DEFORMED_MUGS`` (paper Table 6:
original, flat, tall, fat, new; the longest side is kept at the original's).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import trimesh

from riemann.assets.parts import (
    Color,
    annulus_wedges,
    frustum_part,
    inside_parts,
    sample_surface,
    tube_along_path,
)

HandleShape = Literal["round", "square", "d"]


@dataclass(frozen=True)
class MugParams:
    """One mug. ``radius_bottom``/``radius_top`` are outer radii (a taper gives a cone)."""

    name: str
    radius_bottom: float = 0.05
    radius_top: float = 0.05
    height: float = 0.12
    wall: float = 0.006
    bottom: float = 0.008
    handle_top: float = 0.8  # attachment heights as fractions of the height
    handle_bottom: float = 0.25
    handle_reach: float = 0.045  # how far the handle's outside stands off the wall
    handle_thickness: float = 0.008  # tube radius
    handle_shape: HandleShape = "round"
    color: Color = (0.15, 0.3, 0.85)
    pattern_color: Color | None = None  # stripes on the wall when given
    segments: int = 16

    def __post_init__(self) -> None:
        if min(self.radius_bottom, self.radius_top, self.height, self.wall) <= 0:
            raise ValueError(f"mug {self.name!r}: radii, height and wall must be positive")
        if self.wall >= min(self.radius_bottom, self.radius_top) / 2:
            raise ValueError(f"mug {self.name!r}: wall {self.wall} too thick for its radius")
        if not 0 < self.handle_bottom < self.handle_top < 1:
            raise ValueError(
                f"mug {self.name!r}: need 0 < handle_bottom < handle_top < 1, got "
                f"{self.handle_bottom}, {self.handle_top}"
            )
        if self.handle_shape not in ("round", "square", "d"):
            raise ValueError(
                f"mug {self.name!r}: handle_shape must be round, square or d, "
                f"got {self.handle_shape!r}"
            )

    def radius_at(self, z: float) -> float:
        """Outer radius of the wall at height ``z``."""
        f = float(np.clip(z / self.height, 0.0, 1.0))
        return (1 - f) * self.radius_bottom + f * self.radius_top


def handle_path(p: MugParams, n: int = 10) -> np.ndarray:
    """Centre line of the handle tube in the mug frame: (M, 3), in the xz plane.

    It starts and ends inside the wall so the tube is welded to the body.
    """
    z_top, z_bot = p.handle_top * p.height, p.handle_bottom * p.height
    x_top = p.radius_at(z_top) - p.wall / 2
    x_bot = p.radius_at(z_bot) - p.wall / 2
    x_out = max(x_top, x_bot) + p.handle_reach - p.handle_thickness
    if p.handle_shape == "square":
        pts = [[x_top, z_top], [x_out, z_top], [x_out, z_bot], [x_bot, z_bot]]
        return np.array([[x, 0.0, z] for x, z in pts])
    t = np.linspace(np.pi / 2, -np.pi / 2, n)
    zc, hz = (z_top + z_bot) / 2, (z_top - z_bot) / 2
    x0 = (x_top + x_bot) / 2
    if p.handle_shape == "round":
        x = x0 + (x_out - x0) * np.cos(t)
    else:  # "d": flat outer side, rounded corners
        x = x0 + (x_out - x0) * np.clip(1.6 * np.cos(t), 0, 1)
    return np.stack([x, np.zeros(n), zc + hz * np.sin(t)], axis=1)


def mug_parts(p: MugParams) -> list[trimesh.Trimesh]:
    """The mug's convex parts: wall wedges, the bottom and the handle segments."""
    colors = [p.color] if p.pattern_color is None else [p.color, p.pattern_color]
    wall = annulus_wedges(
        r_in=(p.radius_bottom - p.wall, p.radius_top - p.wall),
        r_out=(p.radius_bottom, p.radius_top),
        z0=0.0,
        z1=p.height,
        n=p.segments,
        colors=colors,
    )
    r_b = p.radius_at(p.bottom) - p.wall / 2
    bottom = frustum_part(p.radius_bottom, r_b, 0.0, p.bottom, p.color, n=p.segments)
    handle = tube_along_path(handle_path(p), p.handle_thickness, p.color)
    return [*wall, bottom, *handle]


def mug_surface(p: MugParams, n: int = 2048, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points and colours on the mug's outer surface, in the mug frame (float32)."""
    return sample_surface(mug_parts(p), n, seed)


def mug_keypoints(
    parts: list[trimesh.Trimesh], depth: float = 0.015, step: float = 0.002
) -> tuple[np.ndarray, np.ndarray]:
    """Rim grasp point and handle-hole centre of any mug in the canonical frame: (3,), (3,).

    Measured from the geometry, not from parameters, so a user's mug mesh gets the same
    expert targets as a procedural one. The rim point lies mid-wall on the -x side,
    ``depth`` below the top; the hole centre is the centroid of the empty cells of the
    xz plane (y = 0) that lie between the body and the handle.
    """
    verts = np.concatenate([p.vertices for p in parts])
    top = float(verts[:, 2].max())
    z = top - depth
    xs = np.arange(0.0, float(-verts[:, 0].min()) + step, step)
    line = np.stack([-xs, np.zeros_like(xs), np.full_like(xs, z)], axis=1)
    solid = inside_parts(parts, line)
    if not solid.any():
        raise ValueError("mug: no wall found on the -x side below the rim")
    wall = xs[solid]
    rim = np.array([-(wall.min() + wall.max()) / 2, 0.0, z])
    gx, gz = np.meshgrid(
        np.arange(0.0, float(verts[:, 0].max()), step), np.arange(0.0, top, step), indexing="ij"
    )
    grid = np.stack([gx.ravel(), np.zeros(gx.size), gz.ravel()], axis=1)
    filled = inside_parts(parts, grid).reshape(gx.shape)
    # A cell is in the hole when, along +x at its height, it has solid on both sides.
    seen_before = np.maximum.accumulate(filled, axis=0)
    seen_after = np.maximum.accumulate(filled[::-1], axis=0)[::-1]
    hole = ~filled & seen_before & seen_after
    hole &= gx > np.abs(rim[0])  # outside the body's cavity
    if not hole.any():
        raise ValueError("mug: no handle hole found on the +x side")
    return rim, np.array([gx[hole].mean(), 0.0, gz[hole].mean()])


def longest_side(p: MugParams) -> float:
    """Largest extent of the mug's bounding box (the quantity paper Table 6 keeps)."""
    path = handle_path(p)
    width = max(p.radius_bottom, p.radius_top) + path[:, 0].max() + p.handle_thickness
    return float(max(width, p.height))


TRAIN_MUGS: dict[str, MugParams] = {
    "blue": MugParams(
        name="blue",
        radius_bottom=0.056,
        radius_top=0.058,
        height=0.14,
        handle_reach=0.05,
        color=(0.15, 0.3, 0.85),
    ),
}

NEW_MUGS: dict[str, MugParams] = {
    "red_patterned": MugParams(
        name="red_patterned",
        radius_bottom=0.05,
        radius_top=0.056,
        height=0.17,
        handle_top=0.78,
        handle_bottom=0.3,
        handle_reach=0.05,
        handle_shape="d",
        color=(0.85, 0.12, 0.1),
        pattern_color=(0.95, 0.9, 0.85),
    ),
    "green_square": MugParams(
        name="green_square",
        radius_bottom=0.058,
        radius_top=0.052,
        height=0.13,
        handle_reach=0.05,
        handle_shape="square",
        color=(0.2, 0.65, 0.3),
    ),
    "yellow_wide": MugParams(
        name="yellow_wide",
        radius_bottom=0.062,
        radius_top=0.064,
        height=0.115,
        handle_top=0.85,
        handle_bottom=0.2,
        handle_reach=0.048,
        color=(0.9, 0.75, 0.15),
    ),
}


def _deformations() -> dict[str, MugParams]:
    """Paper Table 6 deformations of the training mug, longest side kept the same."""
    base = TRAIN_MUGS["blue"]
    flat = replace(
        base,
        name="flat",
        height=0.09,
        radius_bottom=0.058,
        radius_top=0.06,
        handle_top=0.85,
        handle_bottom=0.2,
        handle_reach=0.046,
    )
    tall = replace(
        base,
        name="tall",
        height=0.165,
        radius_bottom=0.045,
        radius_top=0.047,
        handle_top=0.7,
        handle_bottom=0.35,
    )
    fat = replace(
        base, name="fat", height=0.125, radius_bottom=0.066, radius_top=0.066, handle_reach=0.036
    )
    new = replace(
        base,
        name="new",
        height=0.15,
        radius_bottom=0.06,
        radius_top=0.042,
        handle_shape="square",
        handle_reach=0.05,
        handle_top=0.75,
        handle_bottom=0.3,
    )
    return {
        "original": replace(base, name="original"),
        "flat": flat,
        "tall": tall,
        "fat": fat,
        "new": new,
    }


DEFORMED_MUGS: dict[str, MugParams] = _deformations()
