"""Sweeps resume where they stopped, split a grid between workers without duplicates and
record failed cells without stopping (riemann.experiments.sweep, on a tiny synthetic fixture)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from optuna.trial import TrialState

from riemann.experiments.sweep import cell_key, open_storage, open_study
from tests.sweep_fixture import run, sweep

ROOT = Path(__file__).resolve().parent.parent


def _driver(out: Path, r1: str, workers: int = 1) -> subprocess.Popen:
    """The fixture's sweep as its own process (a worker on the storage under ``out``)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(
        [sys.executable, str(ROOT / "tests" / "sweep_fixture.py"), str(out), r1, str(workers)],
        env=env,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _trials(out: Path, r1: list[float]):
    return open_study(sweep(out, r1), open_storage(out, None)).get_trials()


def _completed_per_cell(trials) -> Counter:
    return Counter(t.user_attrs["cell"] for t in trials if t.state == TrialState.COMPLETE)


def _trainings(out: Path, cell: str) -> int:
    """How many riemann.fit runs a cell's folder saw (each appends to its fit.log)."""
    log = out / "trials" / cell / "grasp_rim" / "fit.log"
    return log.read_text().count("Trainable params") if log.exists() else 0


def test_a_killed_sweep_resumes_without_training_a_finished_cell_again(tmp_path):
    r1 = [0.05, 0.06]
    child = _driver(tmp_path, "0.05,0.06")
    deadline = time.time() + 300
    while time.time() < deadline and child.poll() is None:
        if (tmp_path / "study.journal").exists() and _completed_per_cell(_trials(tmp_path, r1)):
            break
        time.sleep(1)
    assert child.poll() is None, "the sweep ended before it could be killed"
    child.send_signal(signal.SIGKILL)
    child.wait()
    first = _trials(tmp_path, r1)
    assert sum(t.state == TrialState.COMPLETE for t in first) == 1
    run(tmp_path, r1)  # the same command again
    trials = _trials(tmp_path, r1)
    cells = [cell_key({"r1": v}) for v in r1]
    assert _completed_per_cell(trials) == Counter(cells), "one finished trial per cell"
    done_first = next(t.user_attrs["cell"] for t in first if t.state == TrialState.COMPLETE)
    assert _trainings(tmp_path, done_first) == 1, "the finished cell was not trained again"
    table = (tmp_path / "results" / "fixture.md").read_text()
    assert table.count("| complete |") == 2


def test_two_workers_split_a_grid_without_duplicates(tmp_path):
    r1 = [0.04, 0.05, 0.06]
    workers = [_driver(tmp_path, "0.04,0.05,0.06") for _ in range(2)]
    assert [w.wait(timeout=600) for w in workers] == [0, 0]
    trials = _trials(tmp_path, r1)
    assert len(trials) == 3, [t.user_attrs.get("cell") for t in trials]
    assert _completed_per_cell(trials) == Counter(cell_key({"r1": v}) for v in r1)
    pids = {t.system_attrs["worker"]["pid"] for t in trials}
    assert pids == {w.pid for w in workers}, "both workers took cells"


def test_a_failing_cell_is_recorded_and_the_sweep_goes_on(tmp_path):
    r1 = [0.01, 0.05]  # r1 = 0.01 < r2 = 0.03: riemann.fit exits with a config error
    run(tmp_path, r1)
    trials = {t.user_attrs["cell"]: t for t in _trials(tmp_path, r1)}
    bad, good = trials[cell_key({"r1": 0.01})], trials[cell_key({"r1": 0.05})]
    assert bad.state == TrialState.FAIL and "failed (exit status" in bad.user_attrs["error"]
    assert good.state == TrialState.COMPLETE and good.value > 0
    run(tmp_path, r1)  # a rerun retries the failed cell only
    again = _trials(tmp_path, r1)
    assert len(again) == 3 and _completed_per_cell(again) == Counter([cell_key({"r1": 0.05})])
    assert "| 0.010 | fail |" in (tmp_path / "results" / "fixture.md").read_text()


def test_a_physics_cell_trains_every_stage_with_its_recipe_and_the_cells_overrides():
    from riemann.experiments.presets import TaskPreset
    from riemann.fit import compose_model_overrides

    sys.path.insert(0, str(ROOT / "sweeps"))
    import radius_ablation

    class Args:
        episodes = 2

    sweep = radius_ablation.full(Args())
    assert len(sweep.cells()) == 15 and sweep.objective == "success_mean"
    stages = sweep.train({"r1": 0.12, "r2": 0.02})
    assert set(stages) == {"pick", "place"}
    place = stages["place"]
    configs = [place[i + 1] for i, arg in enumerate(place) if arg == "--config"]
    preset = TaskPreset.load("mug_on_rack")
    assert [Path(c).name for c in configs] == [p.name for p in preset.recipes["place"]]
    overrides = compose_model_overrides(place)  # as riemann.fit resolves them
    # The recipes' own (the anchor, and the place's phi of 4 layers of 10 cm).
    assert overrides["anchor"] is True and overrides["saliency"]["layers"] == 4
    assert (overrides["r1"], overrides["r2"]) == (0.12, 0.02), "and the cell's"


@pytest.mark.parametrize(
    ("module", "cell", "task", "settings", "evaluation"),
    [
        (
            "turns",
            {"turns": 4},
            "plane_on_shelf",
            ("T", "NP"),
            {"turns": 4, "refine": ("pick", "place")},
        ),
        (
            "registration",
            {"refined": "pick"},
            "mug_on_rack",
            ("T", "NI", "NP"),
            {"turns": 1, "refine": ("pick",)},  # the preset's turns
        ),
        ("registration", {"refined": "none"}, "mug_on_rack", ("T", "NI", "NP"), {"refine": ()}),
    ],
)
def test_a_test_time_cell_evaluates_the_shipped_policy_its_way(
    monkeypatch, tmp_path, module, cell, task, settings, evaluation
):
    """The turns and registration sweeps train nothing and evaluate the shipped
    checkpoints with the cell's turns or refined stages (the preset's otherwise)."""
    import importlib

    import riemann.evaluation.physics

    sys.path.insert(0, str(ROOT / "sweeps"))
    sweeps = importlib.import_module(module)

    class Args:
        episodes = 2

    seen = {}

    def fake_evaluation(task, checkpoints, settings, episodes, seed, **kw):
        seen.update(task=task, settings=settings, stages=set(checkpoints), **kw)
        return {"settings": {s: {"success_rate": 0.5, "stages": {}} for s in settings}}

    monkeypatch.setattr(riemann.evaluation.physics, "evaluate_in_physics", fake_evaluation)
    sweep = sweeps.full(Args())
    assert cell in sweep.cells()
    assert sweep.train(cell) == {}  # the shipped checkpoints, nothing trained
    metrics = sweep.evaluate(cell, {"pick": "p", "place": "q"}, tmp_path)
    assert metrics == {**{f"success_{s}": 0.5 for s in settings}, "success_mean": 0.5}
    assert (seen["task"], seen["settings"], seen["stages"]) == (task, settings, {"pick", "place"})
    assert {k: seen[k] for k in evaluation} == evaluation


def test_a_stage_with_a_mean_geodesic_of_zero_keeps_its_metric():
    """A mean D_geo of exactly 0 is a measurement (the column shows it); only a stage no
    episode reached (NaN, or None) has no metric."""
    from riemann.experiments.sweep import physics_metrics

    def stage(mean):
        return {"geodesic": {"mean": mean, "median": mean, "n": int(mean == mean)}}

    report = {
        "settings": {
            "T": {"success_rate": 1.0, "stages": {"pick": stage(0.0), "place": stage(0.02)}},
            "NP": {"success_rate": 0.5, "stages": {"pick": stage(0.1), "place": stage(math.nan)}},
        }
    }
    report["settings"]["NP"]["stages"]["grasp"] = {"geodesic": {"mean": None}}
    assert physics_metrics(report, ("T", "NP")) == {
        "success_T": 1.0,
        "geodesic_pick_T": 0.0,
        "geodesic_place_T": 0.02,
        "success_NP": 0.5,
        "geodesic_pick_NP": 0.1,
        "success_mean": 0.75,
    }
