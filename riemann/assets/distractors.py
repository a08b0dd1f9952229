"""Distracting objects for the DO and ALL settings: eight kinds, sized and coloured by seed.

Every distractor's frame has its origin at the centre of its footprint, z up, and it
stands stably on a flat table.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh

from riemann.assets.parts import (
    Color,
    annulus_wedges,
    box_part,
    circle,
    convex_part,
    cylinder_part,
    frustum_part,
    tube_along_path,
)


def _box(rng: np.random.Generator, c: Color) -> list[trimesh.Trimesh]:
    e = rng.uniform([0.05, 0.05, 0.04], [0.12, 0.1, 0.12])
    return [box_part(e, (0, 0, e[2] / 2), c)]


def _can(rng: np.random.Generator, c: Color) -> list[trimesh.Trimesh]:
    r, h = rng.uniform(0.03, 0.045), rng.uniform(0.08, 0.14)
    return [cylinder_part(r, 0.0, h, c)]


def _ball(rng: np.random.Generator, c: Color) -> list[trimesh.Trimesh]:
    r = rng.uniform(0.03, 0.05)
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=r).vertices
    # A flattened bottom keeps the ball from rolling off the table.
    sphere[:, 2] = np.maximum(sphere[:, 2], -0.8 * r)
    return [convex_part(sphere + [0, 0, 0.8 * r], c)]


def _cone(rng: np.random.Generator, c: Color) -> list[trimesh.Trimesh]:
    r, h = rng.uniform(0.035, 0.055), rng.uniform(0.08, 0.13)
    return [convex_part(np.concatenate([circle(r, 0.0, 24), [[0, 0, h]]]), c)]


def _bowl(rng: np.random.Generator, c: Color) -> list[trimesh.Trimesh]:
    r, h = rng.uniform(0.06, 0.08), rng.uniform(0.04, 0.06)
    wall = annulus_wedges((0.6 * r - 0.005, r - 0.005), (0.6 * r, r), 0.0, h, 12, [c])
    return [*wall, frustum_part(0.6 * r, 0.6 * r, 0.0, 0.006, c)]


def _ring(rng: np.random.Generator, c: Color) -> list[trimesh.Trimesh]:
    r, t = rng.uniform(0.04, 0.06), rng.uniform(0.008, 0.012)
    a = np.linspace(0, 2 * np.pi, 13)
    path = np.stack([r * np.cos(a), r * np.sin(a), np.full_like(a, t)], axis=1)
    return tube_along_path(path, t, c)


def _bottle(rng: np.random.Generator, c: Color) -> list[trimesh.Trimesh]:
    r, h = rng.uniform(0.028, 0.038), rng.uniform(0.12, 0.18)
    return [
        cylinder_part(r, 0.0, 0.7 * h, c),
        frustum_part(r, 0.35 * r, 0.7 * h - 1e-3, 0.85 * h, c),
        cylinder_part(0.35 * r, 0.85 * h - 1e-3, h, c),
    ]


def _l_block(rng: np.random.Generator, c: Color) -> list[trimesh.Trimesh]:
    a, t, h = rng.uniform(0.08, 0.12), rng.uniform(0.025, 0.035), rng.uniform(0.03, 0.06)
    return [
        box_part((a, t, h), (0, -a / 2 + t / 2, h / 2), c),
        box_part((t, a - t + 1e-3, h), (-a / 2 + t / 2, t / 2, h / 2), c),
    ]


DISTRACTOR_KINDS: dict[str, Callable[[np.random.Generator, Color], list[trimesh.Trimesh]]] = {
    "box": _box,
    "can": _can,
    "ball": _ball,
    "cone": _cone,
    "bowl": _bowl,
    "ring": _ring,
    "bottle": _bottle,
    "l_block": _l_block,
}


def distractor_parts(kind: str, seed: int) -> list[trimesh.Trimesh]:
    """Convex parts of one distractor of ``kind`` with size and colour drawn from ``seed``."""
    if kind not in DISTRACTOR_KINDS:
        raise ValueError(
            f"unknown distractor kind {kind!r}; expected one of {sorted(DISTRACTOR_KINDS)}"
        )
    rng = np.random.default_rng(seed)
    color = tuple(float(v) for v in rng.uniform(0.1, 0.95, 3))
    return DISTRACTOR_KINDS[kind](rng, color)
