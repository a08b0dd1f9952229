"""A user's own mesh file as a task's target object.

The mesh must be in metres and in the task's canonical object frame (see the asset module
of the task's object, e.g. :mod:`riemann.assets.mug`), because the expert's targets are
defined in that frame. Collision needs convex parts: a file with several bodies (OBJ
``o``/``g`` groups, or disconnected pieces) gives one convex part per body, which is how
this package's own assets are made. A single concave body is split by CoACD when the
``coacd`` package is installed; without it the mesh is refused, since one hull would close
a mug's cavity and handle hole.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from riemann.assets.parts import convex_part


class MeshFileError(ValueError):
    """A user mesh file cannot be used as a simulated object; the message says why."""


def _split(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """Connected bodies of ``mesh``; vertices are merged only when that closes the bodies.

    Unmerged, an OBJ written part by part splits into exactly its parts; a triangle soup
    (STL) needs its duplicate vertices merged first.
    """
    bodies = list(mesh.split(only_watertight=False, repair=False))
    if bodies and all(b.is_watertight for b in bodies):
        return bodies
    merged = mesh.copy()
    merged.merge_vertices()
    return list(merged.split(only_watertight=False, repair=False)) or [merged]


def _load_bodies(path: Path) -> list[trimesh.Trimesh]:
    try:
        loaded = trimesh.load(str(path), process=False)
    except Exception as e:  # trimesh raises many types for unreadable files
        raise MeshFileError(
            f"{path}: could not be loaded as a mesh ({type(e).__name__}: {e})"
        ) from e
    if isinstance(loaded, trimesh.Scene):
        meshes = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)]
    elif isinstance(loaded, trimesh.Trimesh):
        meshes = [loaded]
    else:
        raise MeshFileError(f"{path}: holds no triangle mesh (got {type(loaded).__name__})")
    bodies = [b for m in meshes if len(m.faces) for b in _split(m)]
    if not bodies:
        raise MeshFileError(f"{path}: holds no triangles")
    return bodies


def load_user_parts(path: str | Path, color=(0.6, 0.6, 0.6)) -> list[trimesh.Trimesh]:
    """Convex collision parts of the mesh in ``path``; clear errors when it cannot be used.

    Checks: the file loads, every body is watertight (a closed surface, needed for a
    volume, a mass and a collision shape), and the size is plausible for metres.
    """
    path = Path(path)
    if not path.is_file():
        raise MeshFileError(f"{path}: no such mesh file")
    bodies = _load_bodies(path)
    leaky = [i for i, b in enumerate(bodies) if not b.is_watertight]
    if leaky:
        raise MeshFileError(
            f"{path}: body {leaky[0]} of {len(bodies)} is not watertight (open edges or "
            "holes); close the surface (e.g. trimesh's fill_holes) before using it for "
            "collision"
        )
    extent = float(np.ptp(np.concatenate([b.vertices for b in bodies]), axis=0).max())
    if not 0.01 <= extent <= 1.0:
        raise MeshFileError(
            f"{path}: largest extent is {extent:.4g}, expected an object between 0.01 and "
            "1.0 metres (is the file in millimetres?)"
        )
    if len(bodies) > 1:
        return [convex_part(b.vertices, color) for b in bodies]
    body = bodies[0]
    if body.is_convex:
        return [convex_part(body.vertices, color)]
    try:
        import coacd
    except ImportError as e:
        raise MeshFileError(
            f"{path}: a single concave body needs a convex decomposition; split it into "
            "convex parts (one OBJ object each) or `pip install coacd`"
        ) from e
    result = coacd.run_coacd(coacd.Mesh(body.vertices, body.faces), threshold=0.05)
    return [convex_part(np.asarray(v), color) for v, _ in result]
