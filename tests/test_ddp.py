"""Training past one process: Lightning DDP on 2 CPU processes (gloo) splits the demos
between the ranks and resumes from its last checkpoint."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import torch

from riemann.data.demo import list_demos, read_demo

ROOT = Path(__file__).resolve().parent.parent
TINY = json.dumps(
    {
        net: {"layers": 1, "max_degree": 1, "channels": 4}
        for net in ("saliency", "translation", "orientation")
    }
)


def _fit(root: Path, data: Path, epochs: int, *extra: str) -> None:
    command = [
        sys.executable,
        "-m",
        "riemann.fit",
        "--config",
        str(ROOT / "conf" / "recipe" / "synthetic.yaml"),
        f"--data.root={data}",
        "--data.batch_size=1",
        "--trainer.accelerator=cpu",
        "--trainer.devices=2",
        "--trainer.strategy=ddp_find_unused_parameters_true",
        f"--trainer.max_epochs={epochs}",
        f"--trainer.default_root_dir={root}",
        "--trainer.enable_progress_bar=false",
        "--trainer.logger=false",
        "--trainer.callbacks+=tests.ddp_probe.SeenDemos",
        f"--model.model_overrides={TINY}",
        *extra,
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]


def test_two_ranks_train_on_different_demos_and_resume(tmp_path):
    data, root = tmp_path / "data", tmp_path / "run"
    _fit(root, data, 1)
    seen = [json.loads((root / f"seen_rank{r}.json").read_text()) for r in (0, 1)]
    assert seen[0] and seen[1]
    as_set = [{tuple(round(v, 6) for v in t) for t in s} for s in seen]
    assert not as_set[0] & as_set[1], "the ranks saw different demos"
    files = list_demos(data / "synthetic_mug" / "grasp_rim" / "T")
    train = {tuple(round(v, 6) for v in read_demo(f).pose[:3, 3]) for f in files[:10]}
    assert as_set[0] | as_set[1] == train, "together they saw every training demo once"
    last = root / "checkpoints" / "last.ckpt"
    assert torch.load(last, weights_only=False)["epoch"] == 0
    _fit(root, data, 2, f"--ckpt_path={last}")
    assert torch.load(last, weights_only=False)["epoch"] == 1, "it went on from epoch 1"
