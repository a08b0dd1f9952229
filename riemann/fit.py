"""``python -m riemann.fit``: train a policy with LightningCLI.

With no arguments it runs the embedded default: the trainer of ``conf/fit.yaml`` and the
recipe ``conf/recipe/grasp.yaml`` (the mug_on_rack pick stage from 10 simulated
demonstrations, generated and cached on first use), the shipped pick's own recipe. Any
option can be overridden (``--trainer.max_epochs 5``) or a recipe added on top
(``--config my.yaml``);
``--print_config`` shows the resolved configuration, and ``--ckpt_path last`` resumes.
Recipes compose: their ``model.model_overrides`` are merged in the order given
(:func:`compose_model_overrides`), where jsonargparse would keep only the last one.
Every output goes under ``--trainer.default_root_dir``: checkpoint callbacks without a
``dirpath`` write to ``<root>/checkpoints``, and ``logger: true`` means a CSV log and an
offline wandb run under ``<root>``. Every checkpoint records the demonstrations it was
trained on (:class:`riemann.training.callbacks.RecordDemos`) and how long it has trained, over
every resume (:class:`riemann.training.callbacks.TrainingClock`).
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import yaml
from lightning.pytorch.cli import LightningCLI
from lightning.pytorch.loggers import CSVLogger, Logger, WandbLogger

from riemann.data.datamodule import RiEMannDataModule
from riemann.policy import policy_config_from_yaml
from riemann.policy.config import CONF_DIR, deep_merge
from riemann.training.callbacks import RecordDemos, TrainingClock
from riemann.training.module import RiEMannModule

DEFAULT_ROOT = "outputs/fit"  # where outputs go without --trainer.default_root_dir
# The trainer, then the embedded default's recipe; a --config given by the user goes on top.
DEFAULT_CONFIGS = (CONF_DIR / "fit.yaml", CONF_DIR / "recipe" / "grasp.yaml")


OVERRIDES = "--model.model_overrides"
CONFIG_FLAGS = ("-c", "--config")


def compose_model_overrides(args: Sequence[str], configs: Sequence[Path] = DEFAULT_CONFIGS) -> dict:
    """The ``model.model_overrides`` of ``configs`` and then of the ``--config`` files and
    ``--model.model_overrides`` values in ``args``, deep-merged in that order, so that a
    recipe adds to the overrides of the recipes before it; a ``null`` clears them."""
    merged: dict = {}
    for kind, value in [("file", c) for c in configs] + list(_config_sources(args)):
        try:
            if kind == "value":
                overrides = yaml.safe_load(value)
            elif not Path(value).is_file():
                continue  # jsonargparse says that the file is missing
            else:
                model = (yaml.safe_load(Path(value).read_text()) or {}).get("model") or {}
                if "model_overrides" not in model:
                    continue
                overrides = model["model_overrides"]
        except yaml.YAMLError as e:
            raise ValueError(f"{value}: not valid YAML ({e})") from e
        if overrides is not None and not isinstance(overrides, dict):
            raise ValueError(f"{value}: model.model_overrides must be a mapping, got {overrides!r}")
        merged = deep_merge(merged, overrides) if overrides is not None else {}
    return merged


def _config_sources(args: Sequence[str]) -> Iterator[tuple[str, str]]:
    """``("file", path)`` for each ``--config``, ``("value", text)`` for each
    ``--model.model_overrides``, in the order of ``args`` (``--opt value`` or ``--opt=value``)."""
    it = iter(args)
    for arg in it:
        name, eq, value = arg.partition("=")
        if name in (*CONFIG_FLAGS, OVERRIDES):
            value = value if eq else next(it, "")
            yield ("value" if name == OVERRIDES else "file"), value


def with_composed_overrides(args: list[str]) -> list[str]:
    """``args`` with the composed overrides last, where they take the place of every other."""
    if next(_config_sources(args), None) is None:
        return args  # nothing of the user's to compose: the default configs apply as they are
    return [*args, f"{OVERRIDES}={json.dumps(compose_model_overrides(args))}"]


def preprocess_of(model_config: str, model_overrides: dict | None) -> dict:
    """The pre-processing section of the model configuration, for the DataModule."""
    return policy_config_from_yaml(model_config, model_overrides).to_dict()["preprocess"]


class RiEMannCLI(LightningCLI):
    def add_arguments_to_parser(self, parser) -> None:
        parser.link_arguments(
            ("model.model_config", "model.model_overrides"),
            "data.preprocess",
            compute_fn=preprocess_of,
        )

    def before_instantiate_classes(self) -> None:
        config = self.config[self.subcommand] if self.subcommand else self.config
        root_outputs_at(config.trainer)

    def instantiate_trainer(self, **kwargs):
        trainer = self._get(self.config_init, "trainer", default={})
        if trainer.get("logger") in (None, True):
            kwargs["logger"] = default_loggers(trainer.get("default_root_dir") or DEFAULT_ROOT)
        return super().instantiate_trainer(**kwargs)


def root_outputs_at(trainer) -> None:
    """Point checkpoint callbacks without a ``dirpath`` at ``<default_root_dir>/checkpoints``
    (``trainer``: the parsed trainer section)."""
    root = trainer.default_root_dir or DEFAULT_ROOT
    callbacks = trainer.callbacks if isinstance(trainer.callbacks, list) else []
    for callback in callbacks:
        if callback.class_path.endswith("ModelCheckpoint") and not callback.init_args.dirpath:
            callback.init_args.dirpath = f"{root}/checkpoints"


def default_loggers(root: str) -> list[Logger]:
    """A CSV log and an offline wandb run under ``root``: ``logger: true`` in a config."""
    return [
        CSVLogger(root, name="csv"),
        WandbLogger(save_dir=root, project="riemann", offline=True),
    ]


def main(args: list[str] | None = None) -> RiEMannCLI:
    os.environ.setdefault("WANDB_MODE", "offline")
    args = sys.argv[1:] if args is None else args
    if not args or args[0].startswith("-"):
        args = ["fit", *args]
    args = with_composed_overrides(args)
    return RiEMannCLI(
        RiEMannModule,
        RiEMannDataModule,
        args=args,
        parser_kwargs={"fit": {"default_config_files": [str(p) for p in DEFAULT_CONFIGS]}},
        save_config_kwargs={"overwrite": True},
        trainer_defaults={"callbacks": [RecordDemos(), TrainingClock()]},
    )


if __name__ == "__main__":
    main()
