"""A sweep's table: one row per cell with its latest trial's state and metrics.

Rewritten (atomically) after every trial as ``<results>/<name>.md`` and ``.csv``, so a
half-done sweep already shows its cells.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import TrialState

from riemann.experiments.sweep.cells import Sweep, cell_key
from riemann.experiments.sweep.storage import params_of
from riemann.files import write_text
from riemann.tables import markdown_table, write_csv


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.3f}" if math.isfinite(v) else "-"  # NaN: a stage no episode reached
    return str(v)


def write_table(study: optuna.Study, sweep: Sweep, results: Path) -> Path:
    """``<results>/<name>.md`` and ``.csv``: one row per cell, its latest trial's state."""
    latest: dict[str, optuna.trial.FrozenTrial] = {}  # a cell's finished trial, else its last
    for t in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
        key = cell_key(params_of(t))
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
