"""Ablations as resumable Optuna studies: one study per sweep, one trial per grid cell.

A :class:`Sweep` is a grid of parameters, the ``riemann.fit`` arguments each cell trains
with (one run per stage) and the evaluation of its checkpoints. A trial trains through
:func:`riemann.runs.fit_in_subprocess` (the user's own command line, in its own process, so
a crash or out-of-memory kill fails that trial only and the peak memory is the trial's),
evaluates (:func:`riemann.rollout.evaluate_in_physics`, or held-out demos for the synthetic
quick sweeps), and records its metrics as the trial's user attributes. A failing trial is
recorded with its error and the sweep goes on.

Resuming: the study lives in a storage, by default a journal file ``<out>/study.journal``
(safe for several processes on one host), or an RDB URL (``--storage
postgresql://...``, with heartbeats, for workers on several machines). A rerun of the
same command goes on with the same study: every cell that has no finished trial is queued
once (:meth:`optuna.Study.enqueue_trial`, so Optuna's ``GridSampler`` never draws a cell
twice), failed cells and stale ones (their worker died) are queued again, and a retried
cell resumes its training from its own ``last.ckpt``. ``--sampler tpe --trials N`` swaps
the grid for Optuna's TPE over the same values.

Every finished trial rewrites ``<results>/<name>.md`` and ``.csv`` (atomically), so a
half-done sweep already shows its cells. Each training logs to CSV and to an offline
wandb run named after its cell and grouped by the study.
"""

from __future__ import annotations

import argparse
import fcntl
import itertools
import json
import math
import multiprocessing
import os
import socket
import threading
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import RDBStorage
from optuna.storages.journal import JournalFileBackend, JournalStorage
from optuna.trial import TrialState

from riemann.files import write_text
from riemann.policy.config import CONF_DIR
from riemann.runs import fit_in_subprocess
from riemann.sim.settings import SETTINGS
from riemann.tables import markdown_table, write_csv

RESULTS = Path("results/sweeps")
HEARTBEAT_S = 60  # RDB storages: a trial without a heartbeat for GRACE_S is stale
GRACE_S = 300

Params = dict[str, Any]
Metrics = dict[str, float]


@dataclass(frozen=True)
class Sweep:
    """One ablation.

    ``grid``: each parameter's values (the cells are their product, in this order);
    ``train(params) -> {stage: riemann.fit args}`` (an empty dict trains nothing, for
    sweeps that evaluate shipped checkpoints); ``evaluate(params, checkpoints,
    trial_dir) -> metrics``; ``objective``: the metric Optuna records as the trial's
    value, to ``direction``; ``columns``: the metrics shown in the table.
    """

    name: str
    grid: dict[str, list]
    train: Callable[[Params], dict[str, list[str]]]
    evaluate: Callable[[Params, dict[str, Path], Path], Metrics]
    objective: str
    direction: str = "maximize"
    columns: tuple[str, ...] = ()
    description: str = ""
    baseline: dict[str, Path] = field(default_factory=dict)  # checkpoints for train-free sweeps

    def cells(self) -> list[Params]:
        names = list(self.grid)
        return [dict(zip(names, v, strict=True)) for v in itertools.product(*self.grid.values())]


def cell_key(params: Params) -> str:
    """A stable, file-system-safe name of a cell: ``r1=0.16,r2=0.03``."""
    return ",".join(f"{k}={v}" for k, v in params.items()).replace("/", "_").replace(" ", "")


# -- storage and study -----------------------------------------------------------------
def open_storage(out: Path, url: str | None):
    """The journal file under ``out`` by default; an RDB (with heartbeats) for a URL."""
    if url:
        return RDBStorage(url, heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S)
    out.mkdir(parents=True, exist_ok=True)
    return JournalStorage(JournalFileBackend(str(out / "study.journal")))


def open_study(sweep: Sweep, storage, sampler: str = "grid") -> optuna.Study:
    chosen = (
        optuna.samplers.GridSampler(sweep.grid, seed=0)
        if sampler == "grid"
        else optuna.samplers.TPESampler(seed=0)
    )
    return optuna.create_study(
        study_name=sweep.name,
        storage=storage,
        sampler=chosen,
        direction=sweep.direction,
        load_if_exists=True,
    )


def _params_of(trial: optuna.trial.FrozenTrial) -> Params:
    return dict(trial.system_attrs.get("fixed_params") or trial.params)


def _process_start(pid: int) -> str | None:
    """The start time of process ``pid`` (field 22 of /proc/pid/stat), or None if gone:
    with the pid it tells a live worker from a later process that reuses the pid."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def _this_worker() -> dict:
    return {"host": socket.gethostname(), "pid": os.getpid(), "start": _process_start(os.getpid())}


def _is_stale(trial: optuna.trial.FrozenTrial) -> bool:
    worker = trial.system_attrs.get("worker")
    if not worker or worker.get("host") != socket.gethostname():
        return False  # another machine's: its storage's heartbeat decides
    return _process_start(worker["pid"]) != worker.get("start")


def fail_stale_trials(study: optuna.Study) -> int:
    """Mark RUNNING trials whose worker died as FAIL (this host's by process, an RDB's by
    heartbeat); returns how many."""
    failed = 0
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if _is_stale(t):
            study._storage.set_trial_user_attr(t._trial_id, "error", "stale: its worker died")
            study._storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
            failed += 1
    if isinstance(study._storage, RDBStorage):
        failed += len(optuna.storages.fail_stale_trials(study) or [])
    return failed


def queue_open_cells(study: optuna.Study, sweep: Sweep, skip: set[str] = frozenset()) -> int:
    """Enqueue every cell without a finished, running or queued trial (except the cell
    keys in ``skip``); returns how many."""
    taken = {
        cell_key(_params_of(t))
        for t in study.get_trials(deepcopy=False)
        if t.state in (TrialState.COMPLETE, TrialState.RUNNING, TrialState.WAITING)
    }
    added = 0
    for params in sweep.cells():
        if cell_key(params) not in taken | skip:
            study.enqueue_trial(params)
            added += 1
    return added


@contextmanager
def claim_lock(out: Path) -> Iterator[None]:
    """Serialise queueing and claiming cells among this host's workers (a file lock)."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "claim.lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


# -- one trial -------------------------------------------------------------------------
def _loggers(root: Path, study: str, name: str) -> str:
    """The trainer's loggers: CSV, and an offline wandb run per trial grouped by study."""
    return "--trainer.logger=" + json.dumps(
        [
            {
                "class_path": "lightning.pytorch.loggers.CSVLogger",
                "init_args": {"save_dir": str(root), "name": "csv"},
            },
            {
                "class_path": "lightning.pytorch.loggers.WandbLogger",
                "init_args": {
                    "save_dir": str(root),
                    "project": "riemann",
                    "group": study,
                    "name": name,
                    "offline": True,
                },
            },
        ]
    )


def run_cell(sweep: Sweep, params: Params, trial_dir: Path) -> tuple[Metrics, dict]:
    """Train every stage of ``params`` (resuming an interrupted run) and evaluate."""
    checkpoints, training = dict(sweep.baseline), {}
    for stage, args in sweep.train(params).items():
        root = trial_dir / stage
        name = f"{cell_key(params)}/{stage}"
        run = fit_in_subprocess([*args, _loggers(root, sweep.name, name)], root, quiet=True)
        checkpoints[stage], training[stage] = run.checkpoint, run.to_dict()
    return sweep.evaluate(params, checkpoints, trial_dir), training


@contextmanager
def heartbeat(study: optuna.Study, trial: optuna.Trial) -> Iterator[None]:
    """Record the trial's heartbeat while it runs, for storages that watch them (RDB)."""
    storage = study._storage
    if not isinstance(storage, RDBStorage):
        yield
        return
    stop = threading.Event()

    def beat() -> None:
        while True:
            storage.record_heartbeat(trial._trial_id)
            if stop.wait(HEARTBEAT_S):
                return

    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def run_trial(study: optuna.Study, trial: optuna.Trial, sweep: Sweep, out: Path) -> bool:
    """Run one claimed trial to COMPLETE or FAIL (with its error); True if it completed."""
    params = {k: trial.suggest_categorical(k, v) for k, v in sweep.grid.items()}
    trial.set_user_attr("cell", cell_key(params))
    try:
        with heartbeat(study, trial):
            metrics, training = run_cell(sweep, params, out / "trials" / cell_key(params))
        for k, v in metrics.items():
            trial.set_user_attr(k, v)
        trial.set_user_attr("training", training)
        value = metrics[sweep.objective]
        if not math.isfinite(value):
            raise ValueError(f"objective {sweep.objective} is {value}")
    except Exception as e:  # noqa: BLE001 (any failure of one cell is that trial's)
        trial.set_user_attr("error", f"{type(e).__name__}: {e}")
        trial.set_user_attr("traceback", traceback.format_exc()[-4000:])
        study.tell(trial, state=TrialState.FAIL)
        print(f"{sweep.name} {cell_key(params)}: FAILED ({e})", flush=True)
        return False
    study.tell(trial, value)
    print(f"{sweep.name} {cell_key(params)}: {sweep.objective} = {value:.4g}", flush=True)
    return True


# -- the table -------------------------------------------------------------------------
def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.3f}" if math.isfinite(v) else "-"  # NaN: a stage no episode reached
    return str(v)


def write_table(study: optuna.Study, sweep: Sweep, results: Path) -> Path:
    """``<results>/<name>.md`` and ``.csv``: one row per cell, its latest trial's state."""
    latest: dict[str, optuna.trial.FrozenTrial] = {}  # a cell's finished trial, else its last
    for t in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
        key = cell_key(_params_of(t))
        if key not in latest or latest[key].state != TrialState.COMPLETE:
            latest[key] = t
    header = [*sweep.grid, "state", *sweep.columns, "train min", "note"]
    rows = []
    for params in sweep.cells():
        t = latest.get(cell_key(params))
        state = "not started" if t is None else t.state.name.lower()
        attrs = {} if t is None else t.user_attrs
        minutes = sum(r["train_s"] for r in attrs.get("training", {}).values()) / 60
        rows.append(
            [_fmt(params[k]) for k in sweep.grid]
            + [state]
            + [_fmt(attrs[c]) if c in attrs else "-" for c in sweep.columns]
            + [f"{minutes:.1f}" if attrs.get("training") else "-", attrs.get("error", "")]
        )
    results.mkdir(parents=True, exist_ok=True)
    write_csv(results / f"{sweep.name}.csv", header, rows)
    path = results / f"{sweep.name}.md"
    write_text(
        path,
        f"# Sweep {sweep.name}\n\n{sweep.description}\n\nMade by the sweep's script in "
        f"`sweeps/`; objective `{sweep.objective}` ({sweep.direction}). Rewritten after "
        "every trial.\n\n" + markdown_table(header, rows) + "\n",
    )
    return path


# -- the two kinds of cell -------------------------------------------------------------
def physics_sweep(
    name: str,
    task: str,
    grid: dict[str, list],
    overrides: Callable[[Params], dict],
    fit_args: Callable[[Params], list[str]] = lambda p: [],
    settings: tuple[str, ...] = SETTINGS,
    episodes: int = 20,
    env_options: Callable[[Params], dict] = lambda p: {},
    data: Path = Path("data"),
    train: bool = True,
    description: str = "",
    turns: Callable[[Params], int] | None = None,
    refine: Callable[[Params], tuple[str, ...]] | None = None,
) -> Sweep:
    """A sweep on a simulated task: every stage trained as ``conf/tasks/<task>.yaml`` says
    (its recipe, its demos), with the cell's model ``overrides`` and ``fit_args``; the
    checkpoints evaluated in physics on ``settings`` with the cell's ``turns`` of the
    scene and its stages to ``refine`` by registration (by default the preset's).
    ``train=False`` evaluates the shipped checkpoints (``results/checkpoints/<task>/``)
    instead."""
    from riemann.reproduce import TaskPreset, shipped_checkpoint

    preset = TaskPreset.load(task)

    def stages(params: Params) -> dict[str, list[str]]:
        if not train:
            return {}
        return {
            stage: [
                *preset.fit_args(stage, data),
                # merged over the recipes' own by riemann.fit (compose_model_overrides)
                f"--model.model_overrides={json.dumps(overrides(params))}",
                *fit_args(params),
            ]
            for stage in preset.recipes
        }

    def evaluate(params: Params, checkpoints: dict[str, Path], trial_dir: Path) -> Metrics:
        from riemann.rollout import evaluate_in_physics

        report = evaluate_in_physics(
            task,
            checkpoints,
            settings,
            episodes,
            preset.seed,
            out=trial_dir / "eval",
            env_options=env_options(params),
            turns=preset.turns if turns is None else turns(params),
            refine=preset.refine if refine is None else refine(params),
            in_hand=preset.in_hand,
        )
        metrics = {}
        for s, r in report["settings"].items():
            metrics[f"success_{s}"] = r["success_rate"]
            for stage, g in r["stages"].items():
                if math.isfinite(g["geodesic"]["mean"] or math.nan):  # the stage was reached
                    metrics[f"geodesic_{stage}_{s}"] = g["geodesic"]["mean"]
        metrics["success_mean"] = sum(metrics[f"success_{s}"] for s in settings) / len(settings)
        return metrics

    columns = [f"success_{s}" for s in settings] + [
        f"geodesic_{stage}_{s}" for stage in preset.recipes for s in settings
    ]
    baseline = {} if train else {s: shipped_checkpoint(task, s) for s in preset.recipes}
    return Sweep(
        name,
        grid,
        stages,
        evaluate,
        "success_mean",
        "maximize",
        ("success_mean", *columns),
        description,
        baseline,
    )


def shipped_sweep(
    name: str,
    task: str,
    grid: dict[str, list],
    settings: tuple[str, ...],
    episodes: int,
    description: str,
    turns: Callable[[Params], int] | None = None,
    refine: Callable[[Params], tuple[str, ...]] | None = None,
) -> Sweep:
    """The shipped checkpoints of ``task`` (nothing trained) in physics with each cell's
    test-time options: its ``turns`` of the scene, its stages to ``refine``."""
    return physics_sweep(
        name,
        task,
        grid,
        lambda p: {},
        settings=settings,
        episodes=episodes,
        train=False,
        description=description,
        turns=turns,
        refine=refine,
    )


def synthetic_sweep(
    name: str,
    grid: dict[str, list],
    overrides: Callable[[Params], dict],
    fit_args: Callable[[Params], list[str]] = lambda p: [],
    data: Path = Path("outputs/sweeps/synthetic_data"),
    epochs: int = 3,
    description: str = "The synthetic fixture: a smoke run of the sweep machinery, in minutes.",
) -> Sweep:
    """A quick sweep on the synthetic fixture (``conf/recipe/synthetic.yaml``, ``epochs``
    epochs), scored by mean D_geo on 5 held-out synthetic scenes: the ``--quick`` mode of
    every script, for tests and for trying a sweep in minutes."""

    def stages(params: Params) -> dict[str, list[str]]:
        return {
            "grasp_rim": [
                "--config",
                str(CONF_DIR / "recipe" / "synthetic.yaml"),
                f"--data.root={data}",
                f"--trainer.max_epochs={epochs}",
                "--trainer.enable_progress_bar=false",
                "--model.model_overrides=" + json.dumps(overrides(params)),
                *fit_args(params),
            ]
        }

    def evaluate(params: Params, checkpoints: dict[str, Path], trial_dir: Path) -> Metrics:
        from riemann.data.synthetic import write_synthetic_demos
        from riemann.evaluate import evaluate_demos
        from riemann.policy import load_policy

        held_out = data / "held_out"
        write_synthetic_demos(held_out, range(1000, 1005), rotation="z90")
        result = evaluate_demos(load_policy(checkpoints["grasp_rim"]), held_out)
        return {k: v for k, v in result.items() if k.startswith(("mean_", "median_"))}

    columns = (
        "mean_geodesic",
        "median_geodesic",
        "mean_translation_error",
        "mean_rotation_error_deg",
    )
    return Sweep(name, grid, stages, evaluate, "mean_geodesic", "minimize", columns, description)


# -- workers ---------------------------------------------------------------------------
def work(
    sweep: Sweep,
    out: Path,
    storage_url: str | None,
    results: Path,
    sampler: str,
    trials: int | None,
) -> int:
    """One worker: claim cells until none is open (grid) or ``trials`` ran (TPE); returns
    the number of trials it completed. A cell that fails here is retried by the next run,
    not by this one."""
    study = open_study(sweep, open_storage(out, storage_url), sampler)
    completed, failed = 0, set()
    for _ in itertools.count() if trials is None else range(trials):
        with claim_lock(out):
            fail_stale_trials(study)
            if sampler == "grid":
                queue_open_cells(study, sweep, failed)
                if not study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
                    break
            trial = study.ask()
            study._storage.set_trial_system_attr(trial._trial_id, "worker", _this_worker())
        if run_trial(study, trial, sweep, out):
            completed += 1
        else:
            failed.add(trial.user_attrs["cell"])
        write_table(study, sweep, results)
    write_table(study, sweep, results)
    return completed


def run_sweep(
    sweep: Sweep,
    out: Path,
    storage: str | None = None,
    workers: int = 1,
    results: Path = RESULTS,
    sampler: str = "grid",
    trials: int | None = None,
) -> optuna.Study:
    """Run (or go on with) ``sweep`` with ``workers`` processes on one storage."""
    if sampler == "grid" and trials is not None:
        raise ValueError("--trials is for --sampler tpe; the grid runs every cell once")
    args = (sweep, out, storage, results, sampler, trials)
    if workers == 1:
        work(*args)
    else:
        ctx = multiprocessing.get_context("fork")
        procs = [ctx.Process(target=work, args=args) for _ in range(workers)]
        for p in procs:
            p.start()
        for p in procs:
            p.join()
    return open_study(sweep, open_storage(out, storage), sampler)


def parser(name: str, description: str) -> argparse.ArgumentParser:
    """The command line every script in ``sweeps/`` shares."""
    ap = argparse.ArgumentParser(prog=f"python sweeps/{name}.py", description=description)
    ap.add_argument("--quick", action="store_true", help="the synthetic task, 2 cells, minutes")
    ap.add_argument("--storage", help="an Optuna RDB URL (postgresql://...) for many machines")
    ap.add_argument("--out", type=Path, help="study, trials and logs (default outputs/sweeps/NAME)")
    ap.add_argument("--results", type=Path, default=RESULTS, help="where the table goes")
    ap.add_argument("--episodes", type=int, default=20, help="test episodes per setting")
    ap.add_argument("--workers", type=int, default=1, help="processes on this machine")
    ap.add_argument("--sampler", choices=("grid", "tpe"), default="grid")
    ap.add_argument("--trials", type=int, help="trials per worker with --sampler tpe")
    return ap


def main(
    name: str,
    description: str,
    full: Callable[[argparse.Namespace], Sweep],
    quick: Callable[[argparse.Namespace], Sweep],
    argv: list[str] | None = None,
) -> optuna.Study:
    """The body of every script in ``sweeps/``: parse, build the sweep (``quick`` with
    ``--quick``), run or resume it, print its table."""
    args = parser(name, description).parse_args(argv)
    sweep = quick(args) if args.quick else full(args)
    out = args.out or Path("outputs/sweeps") / sweep.name
    study = run_sweep(
        sweep, out, args.storage, args.workers, args.results, args.sampler, args.trials
    )
    print((args.results / f"{sweep.name}.md").read_text())
    return study
