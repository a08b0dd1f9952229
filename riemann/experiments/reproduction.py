"""One task reproduced: each stage trained (unless shipped) and shipped, evaluated in physics.

A stage trains through ``riemann.fit`` in a subprocess (:func:`riemann.training.runs.
fit_in_subprocess`, so each stage's peak memory is its own); its best checkpoint is shipped
to ``results/checkpoints/<task>/<stage>.ckpt`` without what only resuming needs, with the
prediction settings of its table row written into it. Resumable: a shipped stage is not
trained again, an interrupted training resumes from its ``last.ckpt``, and the evaluation
skips the episodes it has finished.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterable
from pathlib import Path

import torch

from riemann.experiments.presets import (
    NETWORK_ALONE,
    NETWORK_ALONE_SETTINGS,
    POLICY,
    TaskPreset,
    policy_results,
    shipped_checkpoint,
)
from riemann.files import atomic_write, write_json
from riemann.policy.settings import CHECKPOINT_KEY as SETTINGS_KEY
from riemann.policy.settings import PredictionSettings
from riemann.policy.templates import write_checkpoint_entries
from riemann.training.runs import fit_in_subprocess

# What only resuming needs: the weight average's own copy of the last step's weights too.
TRAINING_STATE = (
    "optimizer_states",
    "lr_schedulers",
    "loops",
    "callbacks",
    "current_model_state",
    "averaging_state",
)


def ship(checkpoint: Path, target: Path) -> None:
    """Write ``checkpoint`` to ``target`` without what only resuming needs (the optimizer's
    moments are twice the weights): it loads and acts as the training checkpoint does."""
    ckpt = torch.load(checkpoint, map_location="cpu", weights_only=True)
    with atomic_write(target, binary=True) as f:
        torch.save({k: v for k, v in ckpt.items() if k not in TRAINING_STATE}, f)


def record_settings(checkpoint: Path, settings: PredictionSettings) -> None:
    """Write ``settings`` into a shipped checkpoint (atomically; untouched where it records
    them already), so that its predictions without options are its table row's."""
    recorded = torch.load(checkpoint, map_location="cpu", weights_only=True).get(SETTINGS_KEY)
    if recorded != settings.state():
        write_checkpoint_entries(checkpoint, {SETTINGS_KEY: settings.state()})


def train_stage(
    preset: TaskPreset,
    stage: str,
    data: Path,
    work: Path,
    results: Path,
    retrain: bool = False,
    fit_args: tuple[str, ...] = (),
) -> dict:
    """Train ``stage`` (unless shipped already) and ship its best checkpoint; returns the
    training record (seconds, peak memory, where it came from)."""
    target = shipped_checkpoint(preset.task, stage, results)
    record_path = target.with_suffix(".json")
    if target.exists() and record_path.exists() and not retrain:
        return json.loads(record_path.read_text())
    root = work / preset.task / stage
    if retrain and root.exists():
        shutil.rmtree(root)
    print(f"training {preset.task}/{stage}", flush=True)
    run = fit_in_subprocess([*preset.fit_args(stage, data), *fit_args], root)
    ship(run.checkpoint, target)
    record = {
        "task": preset.task,
        "stage": stage,
        "policy": preset.policy,
        "recipe": " ".join(str(p) for p in preset.recipes[stage]),
        "source": str(run.checkpoint),
        "train_s": run.train_s,
        "peak_rss_gb": run.peak_rss_gb,
        "resumed": run.resumed,
        "whole_training_timed": run.whole_training_timed,
        "fit_args": list(fit_args),
    }
    write_json(record_path, record)
    return record


def retrain_stages(preset: TaskPreset, names: Iterable[str] | None) -> set[str]:
    """The stages ``--retrain`` names (None: no flag; empty: every stage), checked against
    the task's, so that a typo fails before any training."""
    if names is None:
        return set()
    names = set(names) or set(preset.recipes)
    unknown = names - set(preset.recipes)
    if unknown:
        raise ValueError(
            f"--retrain: {preset.task} has no stage {', '.join(sorted(unknown))}; "
            f"expected one of {', '.join(preset.recipes)}"
        )
    return names


def reproduce_task(
    preset: TaskPreset,
    data: Path,
    work: Path,
    results: Path,
    retrain: Iterable[str] | None = None,
    episodes: int | None = None,
    fit_args: tuple[str, ...] = (),
    user_mesh: Path | None = None,
) -> dict:
    """Demos, training of every stage, evaluation in physics: one task's rows. The stages
    ``retrain`` names (:func:`retrain_stages`) are trained afresh even if shipped. With
    ``user_mesh``, the stages (shipped, or trained now) are evaluated with the mesh as the
    target object instead (:func:`evaluate_user_mesh`): no table row is made."""
    retrain = retrain_stages(preset, retrain)
    training = {
        s: train_stage(preset, s, data, work, results, s in retrain, fit_args)
        for s in preset.recipes
    }
    if user_mesh is not None:
        return evaluate_user_mesh(preset, user_mesh, results, episodes)
    checkpoints = {s: shipped_checkpoint(preset.task, s, results) for s in preset.recipes}
    for stage, path in checkpoints.items():
        record_settings(path, preset.prediction(stage))
    report = _evaluate(preset, checkpoints, results, episodes)  # as each checkpoint records
    report["training"] = training
    if preset.policy == POLICY:
        evaluate_network_alone(preset, checkpoints, report, results, episodes)
    return report


def evaluate_network_alone(
    preset: TaskPreset,
    checkpoints: dict[str, Path],
    shipped: dict,
    results: Path,
    episodes: int | None = None,
) -> dict:
    """RiEMann's second row: the shipped stages read once, unrefined, on the same episodes.
    Where the shipped configuration is that already (the faucet's), its report is the row."""
    out = policy_results(results, NETWORK_ALONE)
    settings = {s: preset.prediction(s) for s in checkpoints}
    if all(not p.refine and p.turns == 1 and p.modes == 1 for p in settings.values()):
        write_json(out / "eval" / preset.task / "evaluation.json", shipped)
        return shipped
    a = NETWORK_ALONE_SETTINGS
    return _evaluate(
        preset,
        checkpoints,
        out,
        episodes,
        turns=a.turns,
        refine=(),
        in_hand=a.in_hand,
        modes=a.modes,
    )


def _evaluate(
    preset: TaskPreset, checkpoints: dict[str, Path], root: Path, episodes: int | None, **options
) -> dict:
    """The preset's physics evaluation of ``checkpoints``, its report and figures under
    ``root``; ``options`` go to :func:`riemann.evaluation.physics.evaluate_in_physics`
    (settings that override the checkpoints', the scene's ``env_options``)."""
    from riemann.evaluation.physics import evaluate_in_physics

    return evaluate_in_physics(
        preset.task,
        checkpoints,
        preset.settings,
        episodes or preset.episodes,
        preset.seed,
        out=root / "eval" / preset.task,
        figures=root / "figures" / preset.task,
        **options,
    )


def evaluate_user_mesh(
    preset: TaskPreset, mesh: Path, results: Path, episodes: int | None = None
) -> dict:
    """The preset's evaluation of its shipped stages (in the policy's ``results``) with
    ``mesh`` as the target object, under ``results/user_mesh/<mesh name>/``, each stage as
    its checkpoint records."""
    checkpoints = {s: shipped_checkpoint(preset.task, s, results) for s in preset.recipes}
    root = results / "user_mesh" / mesh.stem
    return _evaluate(preset, checkpoints, root, episodes, env_options={"user_mesh": str(mesh)})
