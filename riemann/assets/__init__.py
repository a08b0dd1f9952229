"""Procedural assets (trimesh): every object is a list of convex, coloured parts.

Instances, held-out instances and deformations are parameter sets (dataclasses), never
files, so the whole benchmark is generated. Objects:

* :mod:`~riemann.assets.mug`: mugs (``MugParams``, ``mug_parts``, ``mug_surface``,
  ``TRAIN_MUGS``, ``NEW_MUGS``, ``DEFORMED_MUGS`` for paper Table 6),
* :mod:`~riemann.assets.receivers`: the rack with pegs and the box shelf with supports,
* :mod:`~riemann.assets.plane`: plane models,
* :mod:`~riemann.assets.faucet`: faucets (base + revolute handle, two designs),
* :mod:`~riemann.assets.distractors`: eight kinds of distracting objects,
* :mod:`~riemann.assets.user_mesh`: a user's mesh file as a target object.

:func:`~riemann.assets.parts.sample_surface` samples the outer surface of the union of
parts (points inside another part are dropped), e.g. for synthetic demonstrations.
"""

from riemann.assets.distractors import DISTRACTOR_KINDS, distractor_parts
from riemann.assets.faucet import (
    NEW_FAUCETS,
    TRAIN_FAUCETS,
    FaucetParams,
    faucet_base_parts,
    faucet_handle_parts,
)
from riemann.assets.mug import (
    DEFORMED_MUGS,
    NEW_MUGS,
    TRAIN_MUGS,
    MugParams,
    longest_side,
    mug_keypoints,
    mug_parts,
    mug_surface,
)
from riemann.assets.parts import sample_surface, write_parts_obj
from riemann.assets.plane import NEW_PLANES, TRAIN_PLANES, PlaneParams, plane_parts, plane_surface
from riemann.assets.receivers import (
    Peg,
    RackParams,
    ShelfParams,
    peg_frame,
    rack_parts,
    shelf_parts,
)
from riemann.assets.user_mesh import MeshFileError, load_user_parts

__all__ = [
    "DEFORMED_MUGS",
    "DISTRACTOR_KINDS",
    "NEW_FAUCETS",
    "NEW_MUGS",
    "NEW_PLANES",
    "TRAIN_FAUCETS",
    "TRAIN_MUGS",
    "TRAIN_PLANES",
    "FaucetParams",
    "MeshFileError",
    "MugParams",
    "Peg",
    "PlaneParams",
    "RackParams",
    "ShelfParams",
    "distractor_parts",
    "faucet_base_parts",
    "faucet_handle_parts",
    "load_user_parts",
    "longest_side",
    "mug_keypoints",
    "mug_parts",
    "mug_surface",
    "peg_frame",
    "plane_parts",
    "plane_surface",
    "rack_parts",
    "sample_surface",
    "shelf_parts",
    "write_parts_obj",
]
