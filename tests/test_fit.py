"""End-to-end training through the CLI: checkpoints, loading, resuming."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from riemann import RiEMannPolicy, evaluate
from riemann.data.demo import read_demo
from riemann.fit import main
from riemann.geometry import geodesic_distance
from riemann.policy.config import CONF_DIR

TINY = {
    "saliency": {"layers": 1, "max_degree": 1, "channels": 4},
    "translation": {"layers": 1, "max_degree": 1, "channels": 4},
    "orientation": {"layers": 1, "max_degree": 1, "channels": 4},
}


def fit_args(root, out, epochs, *extra):
    return [
        f"--config={CONF_DIR / 'recipe' / 'synthetic.yaml'}",
        f"--trainer.max_epochs={epochs}",
        "--trainer.enable_progress_bar=false",
        f"--trainer.default_root_dir={out}",
        f'--trainer.logger=[{{"class_path": "lightning.pytorch.loggers.CSVLogger", '
        f'"init_args": {{"save_dir": "{out}", "name": "csv"}}}}]',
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
    last = tmp_path / "checkpoints" / "last.ckpt"
    assert last.exists() and len(list((tmp_path / "checkpoints").glob("best-*.ckpt"))) == 1
    assert (tmp_path / "csv" / "version_0" / "config.yaml").exists()  # SaveConfigCallback
    policy = RiEMannPolicy.load(last)
    assert policy.config.saliency.channels == 4
    demos = torch.load(last, weights_only=True)["demos"]  # what it was trained on
    assert demos["task"] == "synthetic_mug" and demos["stage"] == "grasp_rim"
    assert len(demos["seeds"]) == len(demos["files"]) == 5  # 6 episodes, 1 held out
    assert len(policy.template.points) > 20  # the registration template of those demos
    rng = np.random.default_rng(0)
    out = policy.predict(0.2 * rng.random((300, 3)), rng.random((300, 3)))
    assert out["pose"].shape == (4, 4) and out["direction"] is None

    # The evaluation front end on the same checkpoint: JSON per episode, and a figure.
    demos = synthetic_root / "synthetic_mug" / "grasp_rim" / "T"
    report, figure = tmp_path / "eval.json", tmp_path / "eval.png"
    evaluate.main(
        [
            "--checkpoint",
            str(last),
            "--demos",
            str(demos),
            "--out",
            str(report),
            "--figure",
            str(figure),
        ]
    )
    result = json.loads(report.read_text())[str(demos)]
    assert len(result["episodes"]) == 6
    first = read_demo(demos / result["episodes"][0]["file"])
    expected = geodesic_distance(first.pose, policy.predict(first.xyz, first.rgb)["pose"])
    assert result["episodes"][0]["geodesic"] == pytest.approx(float(expected), rel=1e-6)
    for e in result["episodes"]:  # D_geo^2 = angle^2 + distance^2, from the stage errors
        angle = np.deg2rad(e["rotation_error_deg"])
        assert e["geodesic"] ** 2 == pytest.approx(angle**2 + e["translation_error"] ** 2, rel=1e-4)
    assert figure.stat().st_size > 10_000


def test_default_root_dir_moves_every_output(synthetic_root, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a stray write to outputs/fit would land here
    out = tmp_path / "elsewhere"
    args = [a for a in fit_args(synthetic_root, out, 1) if not a.startswith("--trainer.logger")]
    main(args)  # conf/fit.yaml's loggers and checkpoint callbacks, no paths given
    assert (out / "checkpoints" / "last.ckpt").exists()
    assert (out / "csv" / "version_0" / "metrics.csv").exists() and (out / "wandb").is_dir()
    assert not (tmp_path / "outputs").exists()


def test_interrupted_training_resumes_from_last_checkpoint(synthetic_root, tmp_path):
    main(fit_args(synthetic_root, tmp_path, 1))  # "interrupted" after its first epoch
    assert logged_epochs(tmp_path, 0) == [0]
    first = json.loads((tmp_path / "training_time.json").read_text())
    assert first["train_s"] > 0 and first["resumed_after_s"] == 0
    last = tmp_path / "checkpoints" / "last.ckpt"
    counted = torch.load(last, weights_only=True)["callbacks"]["TrainingClock"]
    cli = main(fit_args(synthetic_root, tmp_path, 3, f"--ckpt_path={last}"))
    assert logged_epochs(tmp_path, 1) == [1, 2]  # continued at epoch 1, not from scratch
    assert cli.trainer.current_epoch == 3
    # The clock went on from what the checkpoint had counted, not from zero.
    second = json.loads((tmp_path / "training_time.json").read_text())
    assert second["resumed_after_s"] == pytest.approx(counted["time_elapsed"]["train"])
    assert second["train_s"] > second["resumed_after_s"] > 0


def test_last_checkpoint_is_the_last_epoch_even_when_validation_stops_improving(
    synthetic_root, tmp_path
):
    # With zero learning rates validation never improves after epoch 0: the best
    # checkpoint stays at epoch 0, last.ckpt must still follow every epoch.
    frozen = [f"--model.lr_{net}=0" for net in ("saliency", "translation", "orientation")]
    main(fit_args(synthetic_root, tmp_path, 3, *frozen))
    checkpoints = tmp_path / "checkpoints"
    assert torch.load(checkpoints / "last.ckpt", weights_only=True)["epoch"] == 2
    assert [p.name for p in checkpoints.glob("best-*.ckpt")] == ["best-epoch=000.ckpt"]


def test_load_rejects_a_foreign_checkpoint(tmp_path):
    path = tmp_path / "other.ckpt"
    torch.save({"state_dict": {}}, path)
    with pytest.raises(ValueError, match="not a RiEMann training checkpoint"):
        RiEMannPolicy.load(path)


def test_the_summary_reads_the_monitored_checkpoint_not_the_last(tmp_path):
    from types import SimpleNamespace

    from lightning.pytorch.callbacks import ModelCheckpoint

    from riemann.training.callbacks import best_checkpoint

    last, best = ModelCheckpoint(filename="last"), ModelCheckpoint(monitor="val/geodesic")
    last.last_model_path, best.best_model_path = str(tmp_path / "l.ckpt"), str(tmp_path / "b.ckpt")
    trainer = SimpleNamespace(checkpoint_callbacks=[last, best])
    assert best_checkpoint(trainer) is None  # neither file exists yet
    (tmp_path / "l.ckpt").touch()
    assert best_checkpoint(trainer) == tmp_path / "l.ckpt"
    (tmp_path / "b.ckpt").touch()
    assert best_checkpoint(trainer) == tmp_path / "b.ckpt"


def test_recipes_add_to_the_overrides_of_the_recipes_before_them(tmp_path, capsys):
    import yaml

    from riemann.fit import compose_model_overrides

    first, second = tmp_path / "first.yaml", tmp_path / "second.yaml"
    first.write_text("model:\n  model_overrides: {r1: 0.1, saliency: {layers: 2, radius: 0.06}}\n")
    second.write_text("model:\n  model_overrides: {direction: true, saliency: {layers: 3}}\n")
    args = ["--config", str(first), f"--config={second}", "--model.model_overrides={r2: 0.02}"]
    with pytest.raises(SystemExit):
        main([*args, "--print_config"])
    printed = yaml.safe_load(capsys.readouterr().out)["model"]["model_overrides"]
    assert printed == {  # over the defaults' (conf/recipe/grasp.yaml's)
        "anchor": True,
        "preprocess": {"voxel_size": None, "spacing": 0.0172, "max_points": None},
        "r1": 0.1,
        "r2": 0.02,
        "direction": True,
        "saliency": {"layers": 3, "radius": 0.06, "max_neighbors": 32},
    }
    cleared = ["--config", str(first), "--model.model_overrides=null", "--config", str(second)]
    assert compose_model_overrides(cleared) == {"direction": True, "saliency": {"layers": 3}}
    with pytest.raises(ValueError, match=r"\[0.1\].*must be a mapping"):
        compose_model_overrides(["--model.model_overrides=[0.1]"])
    broken = tmp_path / "broken.yaml"
    broken.write_text("model: {model_overrides: {r1: [0.1}}\n")
    with pytest.raises(ValueError, match="broken.yaml: not valid YAML"):
        compose_model_overrides(["-c", str(broken)])
