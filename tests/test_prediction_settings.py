"""A checkpoint's prediction settings: recorded, read back, the default of every front."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from riemann.evaluation.networks import NetworkPolicy
from riemann.experiments.presets import TaskPreset
from riemann.experiments.reproduction import record_settings
from riemann.policy import load_policy
from riemann.policy.settings import CHECKPOINT_KEY, PredictionSettings

from .test_rollout import CountingTurns, write_checkpoint


def test_settings_round_trip_and_bad_entries_name_the_file_and_the_field():
    settings = PredictionSettings(turns=8, refine=False, in_hand=True)
    assert PredictionSettings.from_state(settings.state(), "x.ckpt") == settings
    assert settings.override(turns=2) == PredictionSettings(2, False, True)
    assert settings.override() == settings
    with pytest.raises(ValueError, match="x.ckpt: prediction has unknown fields .'turn'."):
        PredictionSettings.from_state({"turn": 8}, "x.ckpt")
    with pytest.raises(ValueError, match="x.ckpt: prediction: turns must be at least 1"):
        PredictionSettings.from_state({"turns": 0}, "x.ckpt")
    with pytest.raises(ValueError, match="x.ckpt: prediction: refine must be true or false"):
        PredictionSettings.from_state({"refine": "yes"}, "x.ckpt")
    with pytest.raises(ValueError, match="x.ckpt: prediction must be a mapping"):
        PredictionSettings.from_state([8], "x.ckpt")


def test_a_shipped_checkpoint_predicts_as_its_preset_says_unless_told_otherwise(
    tmp_path, monkeypatch
):
    path = write_checkpoint(tmp_path / "pick.ckpt")
    assert load_policy(path).settings == PredictionSettings()  # none recorded: one reading
    preset = TaskPreset.load("mug_on_rack")
    record_settings(path, preset.prediction("pick"))
    before = path.stat().st_mtime_ns
    record_settings(path, preset.prediction("pick"))  # the same: the file is left alone
    assert path.stat().st_mtime_ns == before
    assert torch.load(path, weights_only=True)[CHECKPOINT_KEY]["turns"] == preset.turns
    policy = load_policy(path)
    assert policy.settings == PredictionSettings(preset.turns, True, True, 6)  # modes: {pick: 6}

    seen, read_modes = [], policy.read_modes
    monkeypatch.setattr(policy, "read_modes", lambda x, c, k: seen.append(k) or read_modes(x, c, k))
    xyz = np.random.default_rng(0).uniform(-0.1, 0.1, (200, 3))
    policy.predict(xyz, np.full_like(xyz, 0.5))
    policy.predict(xyz, np.full_like(xyz, 0.5), modes=1)
    assert seen == [6]


def test_a_baseline_preset_makes_one_unrefined_reading():
    settings = TaskPreset.load("mug_on_rack", "pointnet2").prediction("pick")
    assert (settings.turns, settings.refine) == (1, False)


def test_the_evaluation_takes_each_stage_s_settings_and_its_options_override_them():
    placer, turner = CountingTurns(None), CountingTurns(np.array([0.0, 0.0, 1.0]))
    placer.settings = PredictionSettings(turns=4, refine=False)
    observation = SimpleNamespace(xyz=np.zeros((5, 3)), rgb=np.zeros((5, 3)))
    NetworkPolicy({"place": placer, "turn": turner}).act("place", observation)
    assert (placer.turns, placer.refined) == ([4], [False])
    NetworkPolicy({"place": placer}, turns=2, refine=["place"]).act("place", observation)
    assert (placer.turns, placer.refined) == ([4, 2], [False, True])


def test_turns_and_modes_are_alternatives_and_one_given_overrides_the_other():
    with pytest.raises(ValueError, match="turns .8. and modes .4. are alternatives"):
        PredictionSettings(turns=8, modes=4)
    with pytest.raises(ValueError, match="modes must be at least 1"):
        PredictionSettings(modes=0)
    assert PredictionSettings(turns=8).override(modes=4) == PredictionSettings(modes=4)
    assert PredictionSettings(modes=4).override(turns=8) == PredictionSettings(turns=8)
    assert PredictionSettings(modes=4).override(turns=1) == PredictionSettings(modes=4)


def test_modes_are_verified_by_registration_and_without_it_the_strongest_is_kept(tmp_path):
    policy = load_policy(write_checkpoint(tmp_path / "pick.ckpt"))
    xyz = np.random.default_rng(0).uniform(-0.15, 0.15, (400, 3))
    rgb = np.full_like(xyz, 0.5)
    strongest = policy.predict(xyz, rgb, refine=False)["pose"]
    np.testing.assert_allclose(policy.predict(xyz, rgb, refine=False, modes=3)["pose"], strongest)

    class LastFits:  # a template whose registration fits the last reading best
        def refine_turns(self, scene, candidates, fallback, keep_depth):
            self.candidates = candidates
            return SimpleNamespace(pose=candidates[-1])

    policy.template = LastFits()
    chosen = policy.predict(xyz, rgb, modes=3)["pose"]
    assert 1 < len(policy.template.candidates) <= 3
    np.testing.assert_allclose(policy.template.candidates[0], strongest, atol=1e-6)
    np.testing.assert_allclose(chosen, policy.template.candidates[-1])
