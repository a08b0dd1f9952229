"""Procedural assets: convex watertight parts, named instances, Table 6 deformations."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from riemann.assets import (
    DEFORMED_MUGS,
    DISTRACTOR_KINDS,
    NEW_FAUCETS,
    NEW_MUGS,
    NEW_PLANES,
    TRAIN_FAUCETS,
    TRAIN_MUGS,
    TRAIN_PLANES,
    MeshFileError,
    MugParams,
    RackParams,
    ShelfParams,
    distractor_parts,
    faucet_base_parts,
    faucet_handle_parts,
    load_user_parts,
    longest_side,
    mug_parts,
    mug_surface,
    plane_parts,
    rack_parts,
    sample_surface,
    shelf_parts,
    write_parts_obj,
)
from riemann.assets.parts import box_part


def _all_part_lists():
    for p in [*TRAIN_MUGS.values(), *NEW_MUGS.values(), *DEFORMED_MUGS.values()]:
        yield p.name, mug_parts(p)
    for p in [*TRAIN_PLANES.values(), *NEW_PLANES.values()]:
        yield p.name, plane_parts(p)
    for p in [*TRAIN_FAUCETS.values(), *NEW_FAUCETS.values()]:
        yield p.name, faucet_base_parts(p) + faucet_handle_parts(p)
    yield "rack", rack_parts(RackParams())
    yield "shelf", shelf_parts(ShelfParams())
    for i, kind in enumerate(DISTRACTOR_KINDS):
        yield kind, distractor_parts(kind, i)


def test_every_part_is_convex_and_watertight():
    for name, parts in _all_part_lists():
        assert len(parts) >= 1, name
        for part in parts:
            assert part.is_watertight and part.is_convex and part.volume > 0, name


def test_mug_has_many_parts_not_one_hull():
    parts = mug_parts(TRAIN_MUGS["blue"])
    assert len(parts) >= 20
    hull_volume = trimesh.util.concatenate(parts).convex_hull.volume
    assert sum(p.volume for p in parts) < 0.5 * hull_volume  # the cavity stays open


def test_instances_differ_and_deformations_keep_the_longest_side():
    assert not set(TRAIN_MUGS) & set(NEW_MUGS)
    assert set(DEFORMED_MUGS) == {"original", "flat", "tall", "fat", "new"}
    ref = longest_side(DEFORMED_MUGS["original"])
    for p in DEFORMED_MUGS.values():
        assert abs(longest_side(p) - ref) < 0.01, p.name


def test_surface_sample_is_seeded_and_skips_shared_faces():
    p = TRAIN_MUGS["blue"]
    xyz, rgb = mug_surface(p, 1000, seed=3)
    assert xyz.shape == (1000, 3) and rgb.shape == (1000, 3) and xyz.dtype == np.float32
    assert rgb.min() >= 0 and rgb.max() <= 1
    np.testing.assert_array_equal(xyz, mug_surface(p, 1000, seed=3)[0])
    # Two overlapping boxes: no sample inside the other box, none on the shared face.
    a = box_part((0.1, 0.1, 0.1), (0, 0, 0), (1, 0, 0))
    b = box_part((0.1, 0.1, 0.1), (0.05, 0, 0), (0, 0, 1))
    pts, _ = sample_surface([a, b], 2000, seed=0)
    inside_both = (pts[:, 0] > 0.0 + 1e-4) & (pts[:, 0] < 0.05 - 1e-4)
    inside_both &= np.all(np.abs(pts[:, 1:]) < 0.05 - 1e-4, axis=1)
    assert not inside_both.any()


def test_bad_mug_parameters_are_named():
    with pytest.raises(ValueError, match="mug 'x'"):
        MugParams(name="x", handle_bottom=0.9, handle_top=0.5)


def test_user_mesh_errors(tmp_path):
    missing = tmp_path / "nope.obj"
    with pytest.raises(MeshFileError, match="no such mesh file"):
        load_user_parts(missing)
    garbage = tmp_path / "bad.obj"
    garbage.write_text("this is not a mesh\n")
    with pytest.raises(MeshFileError, match="bad.obj"):
        load_user_parts(garbage)
    open_box = trimesh.creation.box((0.1, 0.1, 0.1))
    open_box.faces = open_box.faces[:-2]
    leaky = tmp_path / "leaky.stl"
    open_box.export(leaky)
    with pytest.raises(MeshFileError, match="not watertight"):
        load_user_parts(leaky)


def test_user_mesh_with_convex_objects_round_trips(tmp_path):
    path = tmp_path / "mug.obj"
    parts = mug_parts(TRAIN_MUGS["blue"])
    write_parts_obj(parts, str(path))
    loaded = load_user_parts(path)
    assert len(loaded) == len(parts)
