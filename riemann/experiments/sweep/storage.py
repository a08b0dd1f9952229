"""Where a sweep's study lives, and how several workers share it without running a cell twice.

The study lives in a storage, by default a journal file ``<out>/study.journal`` (safe for
several processes on one host), or an RDB URL (``--storage postgresql://...``, with
heartbeats, for workers on several machines). A rerun of the same command goes on with the
same study: every cell that has no finished trial is queued once
(:meth:`optuna.Study.enqueue_trial`, so Optuna's ``GridSampler`` never draws a cell twice),
and failed cells and stale ones (their worker died: this host's told by its process, an
RDB's by its heartbeat) are queued again. Workers of one host take turns to queue and claim
cells under a file lock (:func:`claim_lock`).
"""

from __future__ import annotations

import fcntl
import os
import socket
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import optuna
from optuna.storages import RDBStorage
from optuna.storages.journal import JournalFileBackend, JournalStorage
from optuna.trial import TrialState

from riemann.experiments.sweep.cells import Params, Sweep, cell_key

HEARTBEAT_S = 60  # RDB storages: a trial without a heartbeat for GRACE_S is stale
GRACE_S = 300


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


def params_of(trial: optuna.trial.FrozenTrial) -> Params:
    return dict(trial.system_attrs.get("fixed_params") or trial.params)


def _process_start(pid: int) -> str | None:
    """The start time of process ``pid`` (field 22 of /proc/pid/stat), or None if gone:
    with the pid it tells a live worker from a later process that reuses the pid."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def this_worker() -> dict:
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
        cell_key(params_of(t))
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
