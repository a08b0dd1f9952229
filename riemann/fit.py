"""``python -m riemann.fit``: train a policy with LightningCLI.

With no arguments it runs the embedded default ``conf/fit.yaml``. Any option can be
overridden (``--trainer.max_epochs 5``) or a config added (``--config my.yaml``);
``--print_config`` shows the resolved configuration, and ``--ckpt_path last`` resumes.
"""

from __future__ import annotations

import os
import sys

from lightning.pytorch.cli import LightningCLI

from riemann.config import CONF_DIR, PolicyConfig
from riemann.data.datamodule import RiEMannDataModule
from riemann.module import RiEMannModule


def preprocess_of(model_config: str, model_overrides: dict | None) -> dict:
    """The pre-processing section of the model configuration, for the DataModule."""
    return PolicyConfig.from_yaml(model_config, model_overrides).to_dict()["preprocess"]


class RiEMannCLI(LightningCLI):
    def add_arguments_to_parser(self, parser) -> None:
        parser.link_arguments(
            ("model.model_config", "model.model_overrides"), "data.preprocess",
            compute_fn=preprocess_of,
        )


def main(args: list[str] | None = None) -> RiEMannCLI:
    os.environ.setdefault("WANDB_MODE", "offline")
    args = sys.argv[1:] if args is None else args
    if not args or args[0].startswith("-"):
        args = ["fit", *args]
    return RiEMannCLI(
        RiEMannModule,
        RiEMannDataModule,
        args=args,
        parser_kwargs={"fit": {"default_config_files": [str(CONF_DIR / "fit.yaml")]}},
        save_config_kwargs={"overwrite": True},
    )


if __name__ == "__main__":
    main()
