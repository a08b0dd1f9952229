"""Convex building blocks for procedural assets, and surface sampling of their union.

Every asset in :mod:`riemann.assets` is a list of convex ``trimesh.Trimesh`` parts. Convex
parts are what a physics engine collides exactly, so a mug built from wall wedges, a bottom
and handle segments keeps its cavity and its handle hole (one hull of the whole mug would
close both). Each part carries its colour as face colours, so the renderer and a point
sampler see the same object.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

Color = tuple[float, float, float]


def convex_part(points: np.ndarray, color: Color) -> trimesh.Trimesh:
    """The convex hull of ``points`` (M, 3) as a coloured, watertight part."""
    hull = trimesh.convex.convex_hull(np.asarray(points, dtype=np.float64))
    rgba = np.array([*[int(round(255 * c)) for c in color], 255], dtype=np.uint8)
    hull.visual.face_colors = np.tile(rgba, (len(hull.faces), 1))
    return hull


def box_part(
    extents: Sequence[float],
    center: Sequence[float],
    color: Color,
    rotation: np.ndarray | None = None,
) -> trimesh.Trimesh:
    """An axis-aligned box (optionally rotated about its centre by ``rotation`` (3, 3))."""
    half = np.asarray(extents, dtype=np.float64) / 2
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    pts = corners * half
    if rotation is not None:
        pts = pts @ np.asarray(rotation).T
    return convex_part(pts + np.asarray(center, dtype=np.float64), color)


def circle(radius: float, z: float, n: int, phase: float = 0.0) -> np.ndarray:
    """``n`` points on a horizontal circle of ``radius`` at height ``z``: (n, 3)."""
    a = phase + 2 * np.pi * np.arange(n) / n
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.full(n, z)], axis=1)


def cylinder_part(
    radius: float,
    z0: float,
    z1: float,
    color: Color,
    n: int = 24,
    center_xy: Sequence[float] = (0.0, 0.0),
) -> trimesh.Trimesh:
    """A vertical cylinder (or frustum base) from ``z0`` to ``z1``."""
    pts = np.concatenate([circle(radius, z0, n), circle(radius, z1, n)])
    pts[:, :2] += np.asarray(center_xy)
    return convex_part(pts, color)


def frustum_part(
    r0: float, r1: float, z0: float, z1: float, color: Color, n: int = 24
) -> trimesh.Trimesh:
    """A vertical frustum with radius ``r0`` at ``z0`` and ``r1`` at ``z1``."""
    return convex_part(np.concatenate([circle(r0, z0, n), circle(r1, z1, n)]), color)


def capsule_part(
    a: Sequence[float], b: Sequence[float], radius: float, color: Color
) -> trimesh.Trimesh:
    """A capsule between points ``a`` and ``b``: the hull of two small spheres."""
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=radius).vertices
    return convex_part(np.concatenate([sphere + np.asarray(a), sphere + np.asarray(b)]), color)


def rod_part(
    a: Sequence[float], b: Sequence[float], radius: float, color: Color, n: int = 12
) -> trimesh.Trimesh:
    """A cylinder with flat ends between points ``a`` and ``b`` (any direction)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    axis = (b - a) / np.linalg.norm(b - a)
    helper = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    ang = 2 * np.pi * np.arange(n) / n
    ring = radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
    return convex_part(np.concatenate([ring + a, ring + b]), color)


def annulus_wedges(
    r_in: tuple[float, float],
    r_out: tuple[float, float],
    z0: float,
    z1: float,
    n: int,
    colors: Sequence[Color],
) -> list[trimesh.Trimesh]:
    """A (possibly conical) tube wall split into ``n`` convex wedges.

    ``r_in`` and ``r_out`` are (bottom, top) radii. Wedge ``i`` takes colour
    ``colors[i % len(colors)]``, which gives stripes for a patterned object.
    """
    parts = []
    for i in range(n):
        a = 2 * np.pi * np.array([i, i + 1]) / n
        c, s = np.cos(a), np.sin(a)
        pts = [
            [r * c[k], r * s[k], z]
            for r, z in ((r_in[0], z0), (r_out[0], z0), (r_in[1], z1), (r_out[1], z1))
            for k in (0, 1)
        ]
        parts.append(convex_part(np.array(pts), colors[i % len(colors)]))
    return parts


def tube_along_path(path: np.ndarray, radius: float, color: Color) -> list[trimesh.Trimesh]:
    """Capsule segments along the polyline ``path`` (M, 3): a bent handle or ring."""
    return [capsule_part(path[i], path[i + 1], radius, color) for i in range(len(path) - 1)]


def _halfspaces(part: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Outward face normals and offsets of a convex part: inside iff ``n . x <= d``."""
    normals = part.face_normals
    offsets = np.einsum("ij,ij->i", normals, part.triangles[:, 0])
    return normals, offsets


def inside_parts(
    parts: Sequence[trimesh.Trimesh], points: np.ndarray, tolerance: float = 1e-6
) -> np.ndarray:
    """Whether each of ``points`` (M, 3) lies inside (or on) any of the convex ``parts``."""
    inside = np.zeros(len(points), dtype=bool)
    for part in parts:
        normals, offsets = _halfspaces(part)
        inside |= np.all(points @ normals.T <= offsets + tolerance, axis=1)
    return inside


def sample_surface(
    parts: Sequence[trimesh.Trimesh], n: int, seed: int = 0, tolerance: float = 1e-6
) -> tuple[np.ndarray, np.ndarray]:
    """Sample ``n`` points on the outer surface of the union of convex ``parts``.

    Points are drawn area-weighted on every part and those lying inside (or on the
    boundary of) another part are dropped, so faces shared between neighbouring wedges
    and the ends of overlapping handle segments never show up: the result is a sample
    of the surface a camera could see. Returns ``xyz`` (n, 3) and ``rgb`` (n, 3) in
    [0, 1], both float32; deterministic for a given ``seed``.
    """
    rng = np.random.default_rng(seed)
    areas = np.array([p.area for p in parts])
    spaces = [_halfspaces(p) for p in parts]
    got_xyz: list[np.ndarray] = []
    got_rgb: list[np.ndarray] = []
    have = 0
    while have < n:
        want = max(2 * (n - have), 256)
        counts = rng.multinomial(want, areas / areas.sum())
        for i, (part, k) in enumerate(zip(parts, counts, strict=True)):
            if k == 0:
                continue
            pts, faces = trimesh.sample.sample_surface(part, int(k), seed=int(rng.integers(2**31)))
            keep = np.ones(len(pts), dtype=bool)
            for j, (normals, offsets) in enumerate(spaces):
                if j != i:
                    keep &= ~np.all(pts @ normals.T <= offsets + tolerance, axis=1)
            got_xyz.append(pts[keep])
            got_rgb.append(part.visual.face_colors[faces[keep], :3] / 255.0)
            have += int(keep.sum())
    # Parts were sampled in order: keep a random subset, not the first parts' points.
    keep = rng.permutation(have)[:n]
    xyz = np.concatenate(got_xyz)[keep]
    rgb = np.concatenate(got_rgb)[keep]
    return xyz.astype(np.float32), rgb.astype(np.float32)


def write_parts_obj(parts: Sequence[trimesh.Trimesh], path: str) -> None:
    """Write ``parts`` as one OBJ with one ``o`` object per part.

    SAPIEN's ``add_multiple_convex_collisions_from_file(..., decomposition="none")`` turns
    each object of such a file into one convex collision shape.
    """
    lines = []
    offset = 1
    for i, part in enumerate(parts):
        lines.append(f"o part_{i}")
        lines.extend(f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in part.vertices)
        lines.extend(f"f {a + offset} {b + offset} {c + offset}" for a, b, c in part.faces)
        offset += len(part.vertices)
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
