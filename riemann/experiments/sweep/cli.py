"""The command line every script in ``sweeps/`` shares: parse, build the sweep, run or resume
it, print its table."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import optuna

from riemann.experiments.sweep.cells import RESULTS, Sweep
from riemann.experiments.sweep.trials import run_sweep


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
