"""A tiny sweep for the tests of :mod:`riemann.experiments.sweep`: the synthetic task, a one-layer
model, one epoch, run as ``python tests/sweep_fixture.py OUT [cells]``."""

from __future__ import annotations

import sys
from pathlib import Path

from riemann.experiments.sweep import run_sweep, synthetic_sweep

TINY = {
    net: {"layers": 1, "max_degree": 1, "channels": 4}
    for net in ("saliency", "translation", "orientation")
}


def sweep(out: Path, r1: list[float]):
    """One cell per r1 (r2 = 0.03: an r1 below it is a configuration error, a failed cell)."""
    return synthetic_sweep(
        "fixture",
        {"r1": r1},
        lambda p: {**TINY, "r1": p["r1"], "r2": 0.03},
        data=out / "data",
        epochs=1,
    )


def run(out: Path, r1: list[float], workers: int = 1):
    return run_sweep(sweep(out, r1), out, workers=workers, results=out / "results")


if __name__ == "__main__":
    run(Path(sys.argv[1]), [float(v) for v in sys.argv[2].split(",")], int(sys.argv[3]))
