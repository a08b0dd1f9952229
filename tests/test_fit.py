"""End-to-end training through the CLI: checkpoints, loading, resuming."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from riemann import RiEMannPolicy, evaluate
from riemann.data.demo import read_demo
from riemann.fit import main
from riemann.geometry import geodesic_distance

TINY = {
    "saliency": {"layers": 1, "max_degree": 1, "channels": 4},
    "translation": {"layers": 1, "max_degree": 1, "channels": 4},
    "orientation": {"layers": 1, "max_degree": 1, "channels": 4},
}


def fit_args(root, out, epochs, *extra):
    return [
        f"--trainer.max_epochs={epochs}",
        "--trainer.enable_progress_bar=false",
        f"--trainer.default_root_dir={out}",
        f'--trainer.logger=[{{"class_path": "lightning.pytorch.loggers.CSVLogger", '
        f'"init_args": {{"save_dir": "{out}", "name": "csv"}}}}]',
        f'--trainer.callbacks=[{{"class_path": "lightning.pytorch.callbacks.ModelCheckpoint", '
        f'"init_args": {{"dirpath": "{out}/checkpoints", "monitor": "val/geodesic", '
        f'"save_last": true, "filename": "best"}}}}]',
        f"--model.model_overrides={json.dumps(TINY)}",
        f"--data.root={root}",
        "--data.synthetic_episodes=0",
        "--data.batch_size=2",
        *extra,
    ]


def logged_epochs(out, version):
    with open(out / "csv" / f"version_{version}" / "metrics.csv") as f:
        return sorted({int(r["epoch"]) for r in csv.DictReader(f) if r.get("val/geodesic")})


def test_fit_writes_checkpoints_that_load_and_predict(synthetic_root, tmp_path):
    main(fit_args(synthetic_root, tmp_path, 1))
    last, best = tmp_path / "checkpoints" / "last.ckpt", tmp_path / "checkpoints" / "best.ckpt"
    assert last.exists() and best.exists()
    assert (tmp_path / "csv" / "version_0" / "config.yaml").exists()  # SaveConfigCallback
    policy = RiEMannPolicy.load(last)
    assert policy.config.saliency.channels == 4
    rng = np.random.default_rng(0)
    out = policy.predict(0.2 * rng.random((300, 3)), rng.random((300, 3)))
    assert out["pose"].shape == (4, 4) and out["direction"] is None

    # The evaluation front end on the same checkpoint: JSON per episode, and a figure.
    demos = synthetic_root / "synthetic_mug" / "grasp_rim" / "T"
    report, figure = tmp_path / "eval.json", tmp_path / "eval.png"
    evaluate.main(["--checkpoint", str(last), "--demos", str(demos), "--out", str(report),
                   "--figure", str(figure)])
    result = json.loads(report.read_text())[str(demos)]
    assert len(result["episodes"]) == 6
    first = read_demo(demos / result["episodes"][0]["file"])
    expected = geodesic_distance(first.pose, policy.predict(first.xyz, first.rgb)["pose"])
    assert result["episodes"][0]["geodesic"] == pytest.approx(float(expected), rel=1e-6)
    assert figure.stat().st_size > 10_000


def test_interrupted_training_resumes_from_last_checkpoint(synthetic_root, tmp_path):
    main(fit_args(synthetic_root, tmp_path, 1))  # "interrupted" after its first epoch
    assert logged_epochs(tmp_path, 0) == [0]
    cli = main(fit_args(synthetic_root, tmp_path, 3,
                        f"--ckpt_path={tmp_path / 'checkpoints' / 'last.ckpt'}"))
    assert logged_epochs(tmp_path, 1) == [1, 2]  # continued at epoch 1, not from scratch
    assert cli.trainer.current_epoch == 3


def test_load_rejects_a_foreign_checkpoint(tmp_path):
    import torch

    path = tmp_path / "other.ckpt"
    torch.save({"state_dict": {}}, path)
    with pytest.raises(ValueError, match="not a RiEMann training checkpoint"):
        RiEMannPolicy.load(path)
