"""The kinds of sweep the scripts in ``sweeps/`` build: a simulated task trained and evaluated
in physics (:func:`physics_sweep`), the shipped checkpoints under test-time options
(:func:`shipped_sweep`), and the synthetic fixture for a sweep in minutes
(:func:`synthetic_sweep`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from riemann.experiments.sweep.cells import Metrics, Params, Sweep
from riemann.policy.config import CONF_DIR
from riemann.sim.settings import SETTINGS

if TYPE_CHECKING:
    from riemann.experiments.presets import TaskPreset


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
    from riemann.experiments.presets import TaskPreset, shipped_checkpoint

    preset = TaskPreset.load(task)
    stages = _preset_training(preset, data, overrides, fit_args) if train else lambda p: {}

    def evaluate(params: Params, checkpoints: dict[str, Path], trial_dir: Path) -> Metrics:
        from riemann.evaluation.physics import evaluate_in_physics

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
        return physics_metrics(report, settings)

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


def _preset_training(
    preset: TaskPreset,
    data: Path,
    overrides: Callable[[Params], dict],
    fit_args: Callable[[Params], list],
) -> Callable[[Params], dict[str, list[str]]]:
    """A cell's ``riemann.fit`` arguments per stage: the preset's (its recipes, its demos
    under ``data``), the cell's model ``overrides`` and its ``fit_args``."""

    def stages(params: Params) -> dict[str, list[str]]:
        return {
            stage: [
                *preset.fit_args(stage, data),
                # merged over the recipes' own by riemann.fit (compose_model_overrides)
                f"--model.model_overrides={json.dumps(overrides(params))}",
                *fit_args(params),
            ]
            for stage in preset.recipes
        }

    return stages


def physics_metrics(report: dict, settings: tuple[str, ...]) -> Metrics:
    """A physics evaluation's metrics for a trial: each setting's success rate, each stage's
    mean D_geo where an episode reached the stage (a mean of 0 included), and the mean
    success over ``settings`` (the objective)."""
    metrics = {}
    for s, r in report["settings"].items():
        metrics[f"success_{s}"] = r["success_rate"]
        for stage, g in r["stages"].items():
            mean = g["geodesic"]["mean"]
            if mean is not None and math.isfinite(mean):  # NaN or None: no episode reached it
                metrics[f"geodesic_{stage}_{s}"] = mean
    metrics["success_mean"] = sum(metrics[f"success_{s}"] for s in settings) / len(settings)
    return metrics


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
        from riemann.evaluation.offline import evaluate_demos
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
