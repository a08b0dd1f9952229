"""A sweep's trials run: each cell trained, evaluated and recorded, by one or more workers.

A trial trains every stage of its cell through :func:`riemann.training.runs.fit_in_subprocess`
(the user's own command line, in its own process, so a crash or out-of-memory kill fails
that trial only and the peak memory is the trial's; a retried cell resumes its training
from its own ``last.ckpt``), evaluates the checkpoints, and records its metrics as the
trial's user attributes. A failing trial is recorded with its error and the sweep goes on.
Each training logs to CSV and to an offline wandb run named after its cell and grouped by
the study. Every finished trial rewrites the table (:mod:`riemann.experiments.sweep.table`).
"""

from __future__ import annotations

import itertools
import json
import math
import multiprocessing
import traceback
from pathlib import Path

import optuna
from optuna.trial import TrialState

from riemann.experiments.sweep.cells import RESULTS, Metrics, Params, Sweep, cell_key
from riemann.experiments.sweep.storage import (
    claim_lock,
    fail_stale_trials,
    heartbeat,
    open_storage,
    open_study,
    queue_open_cells,
    this_worker,
)
from riemann.experiments.sweep.table import write_table
from riemann.training.runs import fit_in_subprocess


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
            study._storage.set_trial_system_attr(trial._trial_id, "worker", this_worker())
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
