"""Lightning callbacks of ``riemann.fit``: what a checkpoint records about its data, and the
summary a user reads when training ends."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning as L
from lightning.pytorch.callbacks import Timer

from riemann.files import write_json

TRAINING_TIME = "training_time.json"  # written under the run's root when training ends


class RecordDemos(L.Callback):
    """Write the demonstrations a policy was trained on into its checkpoints
    (``checkpoint["demos"]``: task, stage, setting, episode seeds, file names), so that
    evaluation can refuse test scenes the policy saw and a checkpoint used for the wrong
    task or stage."""

    def on_save_checkpoint(self, trainer, pl_module, checkpoint: dict[str, Any]) -> None:
        dm = trainer.datamodule
        if dm is None or not hasattr(dm, "train_files"):
            return
        checkpoint["demos"] = {
            "task": dm.hparams.task,
            "stage": dm.hparams.stage,
            "setting": dm.hparams.setting,
            "seeds": sorted(dm.train_seeds),
            "files": [p.name for p in dm.train_files],
        }


class TrainingClock(Timer):
    """Lightning's :class:`Timer`, whose elapsed training time every checkpoint carries, so
    that a run resumed from ``last.ckpt`` goes on counting; when training ends it writes
    ``<default_root_dir>/training_time.json``: ``train_s`` (the whole training, validation
    included, over every resume) and ``resumed_after_s`` (what the checkpoint it resumed
    from had counted; 0 for a fresh run or a checkpoint written before this clock)."""

    def __init__(self) -> None:
        super().__init__(duration=None)
        self.resumed_after_s = 0.0

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        super().load_state_dict(state_dict)
        self.resumed_after_s = float(state_dict.get("time_elapsed", {}).get("train", 0.0))

    def on_train_end(self, trainer, pl_module) -> None:
        super().on_train_end(trainer, pl_module)
        if trainer.is_global_zero:
            write_json(
                Path(trainer.default_root_dir) / TRAINING_TIME,
                {"train_s": self.time_elapsed("train"), "resumed_after_s": self.resumed_after_s},
            )


def best_checkpoint(trainer: L.Trainer) -> Path | None:
    """The best checkpoint by a monitored metric, else the last one written."""
    callbacks = trainer.checkpoint_callbacks
    for callback in sorted(callbacks, key=lambda c: c.monitor is None):
        path = callback.best_model_path if callback.monitor else callback.last_model_path
        if path and Path(path).is_file():
            return Path(path)
    return None


class HeldOutSummary(L.Callback):
    """When training ends, score the best checkpoint on held-out demonstrations of each of
    ``settings`` (``episodes`` each, demo seeds from ``seed``; simulated and cached under
    the data root on first use) and print where the checkpoint is and how to evaluate it
    in physics."""

    def __init__(
        self, settings: tuple[str, ...] = ("T", "NP"), episodes: int = 5, seed: int = 1000
    ) -> None:
        self.settings, self.episodes, self.seed = tuple(settings), episodes, seed

    def on_fit_end(self, trainer, pl_module) -> None:
        from riemann.sim import TASKS

        if (
            not trainer.is_global_zero
            or trainer.fast_dev_run
            or trainer.datamodule.hparams.task not in TASKS
        ):
            return
        from riemann.evaluation.offline import evaluate_demos, summary_line
        from riemann.policy import load_policy
        from riemann.sim.recording import generate

        dm = trainer.datamodule
        h = dm.hparams
        ckpt = best_checkpoint(trainer)
        if ckpt is None:
            return
        policy = load_policy(ckpt)
        lines = [f"\nbest checkpoint: {ckpt}"]
        for setting in self.settings:
            root = Path(h.root) / "held_out"
            generate(h.task, setting, self.episodes, self.seed, root, skip_existing=True)
            directory = root / h.task / h.stage / setting
            lines.append(f"held-out {setting}: {summary_line(evaluate_demos(policy, directory))}")
        lines.append(
            "evaluate it in physics: python -m riemann.evaluate --task "
            f"{h.task} --checkpoints {h.stage}={ckpt} --settings T NI NP DO ALL --episodes 20 "
            "--turns 8"
        )
        print("\n".join(lines))
