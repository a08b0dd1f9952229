"""What a sweep is: a grid of parameters, how each cell trains and is evaluated, and its name.

Every other module of :mod:`riemann.experiments.sweep` works on a :class:`Sweep`; a
cell's key (:func:`cell_key`) names its trial, its folder and its row of the table.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

RESULTS = Path("results/sweeps")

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
