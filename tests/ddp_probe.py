"""A callback for the DDP test: each rank writes the demos it trained on in epoch 0."""

from __future__ import annotations

import json
from pathlib import Path

import lightning as L


class SeenDemos(L.Callback):
    """``<root>/seen_rank<r>.json``: the target translations (one per demo) of epoch 0."""

    def __init__(self) -> None:
        self.seen: list[list[float]] = []

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if trainer.current_epoch == 0:
            self.seen += [p[:3, 3].tolist() for p in batch["pose"]]

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        if trainer.current_epoch == 0:
            path = Path(trainer.default_root_dir) / f"seen_rank{trainer.global_rank}.json"
            path.write_text(json.dumps(self.seen))
