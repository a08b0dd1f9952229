"""``riemann.fit`` as a child process: the same command line a user types, its own memory
(so a stage's peak resident set is its own), and no orphan when the parent is killed.

Used by the commands that train many policies in one run (:mod:`riemann.reproduce`,
:mod:`riemann.experiments.sweep`).
"""

from __future__ import annotations

import ctypes
import json
import os
import signal
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

from riemann.training.callbacks import TRAINING_TIME


@dataclass(frozen=True)
class FitRun:
    """One finished ``riemann.fit`` run under ``root``."""

    root: Path
    checkpoint: Path  # the best checkpoint by validation D_geo, else the last
    train_s: float  # the training loop's seconds, over every resume (TrainingClock)
    peak_rss_gb: float  # this process's peak only
    resumed: bool  # it went on from an interrupted run's last.ckpt
    whole_training_timed: bool  # False: resumed from a checkpoint without a clock

    def to_dict(self) -> dict:
        return {k: str(v) if isinstance(v, Path) else v for k, v in asdict(self).items()}


def _die_with_parent() -> None:
    """In the child: be killed when the parent dies (Linux), so a killed sweep or
    reproduction leaves no training behind that would race its own rerun."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def fit_in_subprocess(args: list[str], root: Path, quiet: bool = False) -> FitRun:
    """Run ``python -m riemann.fit ARGS --trainer.default_root_dir=ROOT`` and wait for it.

    An interrupted run under ``root`` goes on from its ``last.ckpt``, and its training time
    from what that checkpoint had counted. Raises RuntimeError if the training fails;
    ``quiet`` sends its output to ``root/fit.log`` instead of the terminal.
    """
    root = Path(root)
    last = root / "checkpoints" / "last.ckpt"
    command = [sys.executable, "-m", "riemann.fit", *args, f"--trainer.default_root_dir={root}"]
    resumed = last.exists()
    if resumed:
        command.append(f"--ckpt_path={last}")
    root.mkdir(parents=True, exist_ok=True)
    clock = root / TRAINING_TIME
    clock.unlink(missing_ok=True)  # a finished run's, not this one's
    log = open(root / "fit.log", "a") if quiet else None  # noqa: SIM115 (closed below)
    print(f"training: {' '.join(command[1:])}", flush=True)
    try:
        child = subprocess.Popen(
            command,
            stdout=log,
            stderr=subprocess.STDOUT if quiet else None,
            preexec_fn=_die_with_parent,
        )
        _, status, usage = os.wait4(child.pid, 0)
    finally:
        if log is not None:
            log.close()
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        where = f"; see {root / 'fit.log'}" if quiet else "; see the output above"
        raise RuntimeError(f"riemann.fit under {root} failed (exit status {code}){where}")
    if not clock.is_file():
        raise RuntimeError(f"riemann.fit under {root} finished without writing {clock}")
    timed = json.loads(clock.read_text())
    best = sorted((root / "checkpoints").glob("best-*.ckpt"))
    return FitRun(
        root=root,
        checkpoint=best[-1] if best else last,
        train_s=timed["train_s"],
        peak_rss_gb=usage.ru_maxrss * 1024 / 1e9,  # Linux reports KiB
        resumed=resumed,
        whole_training_timed=not resumed or timed["resumed_after_s"] > 0,
    )
