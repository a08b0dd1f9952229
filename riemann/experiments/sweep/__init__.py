"""Ablations as resumable Optuna studies: one study per sweep, one trial per grid cell.

A :class:`Sweep` (:mod:`~riemann.experiments.sweep.cells`) is a grid of parameters, the
``riemann.fit`` arguments each cell trains with (one run per stage) and the evaluation of
its checkpoints; :mod:`~riemann.experiments.sweep.factories` builds the kinds the scripts in
``sweeps/`` use. :mod:`~riemann.experiments.sweep.storage` keeps the study (a journal file,
or an RDB for several machines) and hands cells to workers without running one twice;
:mod:`~riemann.experiments.sweep.trials` trains, evaluates and records each cell, a failing
one recorded with its error while the sweep goes on;
:mod:`~riemann.experiments.sweep.table` writes the table after every trial;
:mod:`~riemann.experiments.sweep.cli` is the command line the scripts share. A rerun of a
script goes on with its study; ``--sampler tpe --trials N`` swaps the grid for Optuna's TPE
over the same values.
"""

from riemann.experiments.sweep.cells import RESULTS, Metrics, Params, Sweep, cell_key
from riemann.experiments.sweep.cli import main, parser
from riemann.experiments.sweep.factories import (
    physics_metrics,
    physics_sweep,
    shipped_sweep,
    synthetic_sweep,
)
from riemann.experiments.sweep.storage import open_storage, open_study
from riemann.experiments.sweep.table import write_table
from riemann.experiments.sweep.trials import run_sweep

__all__ = [
    "RESULTS",
    "Metrics",
    "Params",
    "Sweep",
    "cell_key",
    "main",
    "open_storage",
    "open_study",
    "parser",
    "physics_metrics",
    "physics_sweep",
    "run_sweep",
    "shipped_sweep",
    "synthetic_sweep",
    "write_table",
]
