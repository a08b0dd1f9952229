"""The settings' layout distributions, from the sampler alone (no physics, no rendering)."""

from __future__ import annotations

import numpy as np
import pytest

from riemann.sim.settings import (
    LAYOUT_SPECS,
    SETTINGS,
    TASKS,
    TEST_SEED_START,
    YAW_RANGE,
    sample_layout,
)
from riemann.sim.table import REGIONS, height_at, region_at
from riemann.sim.tasks import instance_names

SEEDS = range(TEST_SEED_START, TEST_SEED_START + 60)


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _layouts(task, setting):
    return [sample_layout(task, setting, s, instance_names(task)) for s in SEEDS]


@pytest.mark.parametrize("task", TASKS)
def test_training_setting_fixed_quarters_and_z_rotations_within_90_degrees(task):
    spec = LAYOUT_SPECS[task]
    for lay in _layouts(task, "T"):
        assert lay.target.region == spec.target_region
        assert lay.target.rotation is None and not lay.distractors
        assert lay.instance in instance_names(task)[0]
        centre = np.arctan2(-lay.target.xy[1], -lay.target.xy[0])
        assert abs(_wrap(lay.target.yaw - centre - spec.target_yaw)) <= YAW_RANGE / 2 + 1e-9
        assert region_at(lay.target.xy)[0].name == spec.target_region
        if lay.receiver is not None:
            assert lay.receiver.region == spec.receiver_region


@pytest.mark.parametrize("task", ["mug_on_rack", "plane_on_shelf"])
def test_new_poses_are_arbitrary_3d_rotations_anywhere(task):
    lays = _layouts(task, "NP")
    tilts = np.degrees([np.arccos(np.clip(lay.target.rotation[2, 2], -1, 1)) for lay in lays])
    assert tilts.max() > 120 and (tilts > 45).mean() > 0.4  # not only about z
    assert len({lay.target.region for lay in lays}) == len(REGIONS)
    assert len({lay.receiver.region for lay in lays}) == len(REGIONS)
    for lay in lays:
        R = lay.target.rotation
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
        assert np.isclose(np.linalg.det(R), 1.0)


def test_faucet_new_poses_turn_about_z_and_move_the_handle():
    lays = _layouts("turn_faucet", "NP")
    assert all(lay.target.rotation is None for lay in lays)
    yaws = np.array([lay.target.yaw for lay in lays])
    assert np.ptp(yaws) > np.pi  # any yaw, not the T range
    angles = np.array([lay.handle_angle for lay in lays])
    assert angles.min() >= 0 and angles.max() > np.deg2rad(20)
    assert all(lay.handle_angle == 0 for lay in _layouts("turn_faucet", "T"))


@pytest.mark.parametrize("task", TASKS)
def test_new_instances_distractors_and_all(task):
    train, held_out = instance_names(task)
    assert not set(train) & set(held_out)
    assert all(lay.instance in held_out for lay in _layouts(task, "NI"))
    for lay in _layouts(task, "DO"):
        assert 3 <= len(lay.distractors) <= 5 and lay.instance in train
    kinds = {k for lay in _layouts(task, "DO") for k, _, _ in lay.distractors}
    assert len(kinds) >= 6
    for lay in _layouts(task, "ALL"):
        assert lay.instance in held_out and lay.distractors
        assert task == "turn_faucet" or lay.target.rotation is not None


@pytest.mark.parametrize("setting", SETTINGS)
def test_footprints_do_not_overlap_and_stand_on_the_table(setting):
    for task in TASKS:
        for lay in _layouts(task, setting):
            spots = [lay.target.xy] + ([lay.receiver.xy] if lay.receiver else [])
            spots += [p.xy for _, _, p in lay.distractors]
            assert np.all(np.isfinite(height_at(np.array(spots))))
            if len(spots) > 1:
                d = np.linalg.norm(np.array(spots)[:, None] - np.array(spots)[None], axis=-1)
                assert d[np.triu_indices(len(spots), 1)].min() > 0.15


def test_same_seed_same_layout_and_errors_name_the_choices():
    a = sample_layout("mug_on_rack", "ALL", 7, instance_names("mug_on_rack"))
    b = sample_layout("mug_on_rack", "ALL", 7, instance_names("mug_on_rack"))
    np.testing.assert_array_equal(a.target.rotation, b.target.rotation)
    assert [k for k, _, _ in a.distractors] == [k for k, _, _ in b.distractors]
    with pytest.raises(ValueError, match="unknown task 'mug'.*mug_on_rack"):
        sample_layout("mug", "T", 0, ([], []))
    with pytest.raises(ValueError, match="unknown setting 'X'.*T, NI, NP, DO, ALL"):
        sample_layout("mug_on_rack", "X", 0, ([], []))
