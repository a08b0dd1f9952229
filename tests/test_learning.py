"""Learning on synthetic demonstrations: 10 episodes of z-rotations within 90 degrees.

Held-out episodes of the same distribution, and with arbitrary 3D rotations of the mug
(the generalisation that equivariance buys), held 5 cm clear of the table. The same
rotations resting on the table are reported, not asserted: where the mug lies on its rim,
the rim grasp is inside the table and the table's points change the rim's own geometry,
which no rigid motion of a training scene contains. Slow: minutes on a 2-core CPU.
Seeds: training 0..9, validation 10..14, tests 1000..1019 (z90) and 2000..2019 (so3).
``RIEMANN_LEARNING_EPOCHS`` sets the epochs, ``RIEMANN_LEARNING_OUT`` a folder for the
summary JSON and figure of each backbone, ``RIEMANN_LEARNING_ARGS`` extra ``riemann.fit``
arguments (a variant of the recipe, e.g. ``--model.loss.heatmap_weight=0.01``).
"""

from __future__ import annotations

import json
import os
import shlex
import time
from pathlib import Path

import pytest

from riemann.data.demo import demo_dir
from riemann.data.synthetic import STAGE, TASK, write_synthetic_demos
from riemann.evaluation.offline import evaluate_demos, figure_of
from riemann.files import write_json
from riemann.fit import main
from riemann.policy import RiEMannPolicy
from riemann.policy.config import CONF_DIR

EPOCHS = int(os.environ.get("RIEMANN_LEARNING_EPOCHS", "90"))
EXTRA_ARGS = shlex.split(os.environ.get("RIEMANN_LEARNING_ARGS", ""))
CLEARANCE = 0.05  # metres between the so3 mug and the table: room for the fingers


@pytest.mark.slow
@pytest.mark.parametrize("backbone", ["tp", "so2"])
def test_cpu_preset_learns_and_generalises_to_3d_rotations(tmp_path, backbone):
    root = tmp_path / "data"
    write_synthetic_demos(demo_dir(root, TASK, STAGE, "T"), range(10))
    write_synthetic_demos(demo_dir(root, TASK, STAGE, "val"), range(10, 15))
    z90 = demo_dir(root, TASK, STAGE, "test_z90")
    so3 = demo_dir(root, TASK, STAGE, "test_so3")
    resting = demo_dir(root, TASK, STAGE, "test_so3_resting")
    write_synthetic_demos(z90, range(1000, 1020), rotation="z90")
    write_synthetic_demos(so3, range(2000, 2020), rotation="so3", clearance=CLEARANCE)
    write_synthetic_demos(resting, range(2000, 2020), rotation="so3")
    out = tmp_path / "fit"
    start = time.perf_counter()
    main(
        [
            f"--config={CONF_DIR / 'recipe' / 'synthetic.yaml'}",
            f"--trainer.max_epochs={EPOCHS}",
            "--trainer.enable_progress_bar=false",
            f"--trainer.default_root_dir={out}",
            f'--trainer.logger=[{{"class_path": "lightning.pytorch.loggers.CSVLogger", '
            f'"init_args": {{"save_dir": "{out}"}}}}]',
            f'--trainer.callbacks=[{{"class_path": "lightning.pytorch.callbacks.ModelCheckpoint", '
            f'"init_args": {{"dirpath": "{out}/ckpt", "monitor": "val/geodesic", '
            f'"filename": "best"}}}}]',
            f"--data.root={root}",
            "--data.val_setting=val",
            "--data.synthetic_episodes=0",
            "--data.batch_size=1",
            f'--model.model_overrides={{"backbone": "{backbone}"}}',
            # The recipe is conf/recipe/synthetic.yaml's, its decay at half the epochs.
            f"--model.lr_step_epochs={EPOCHS // 2}",
            *EXTRA_ARGS,
        ]
    )
    minutes = (time.perf_counter() - start) / 60
    policy = RiEMannPolicy.load(out / "ckpt" / "best.ckpt")
    same, rotated = evaluate_demos(policy, z90), evaluate_demos(policy, so3)
    on_table = evaluate_demos(policy, resting)
    summary = {"backbone": backbone, "epochs": EPOCHS, "train_minutes": minutes}
    for name, result in (("z90", same), ("so3", rotated), ("so3_resting", on_table)):
        summary.update(
            {
                f"{name}_{k}": v
                for k, v in result.items()  # every stage's error
                if k.startswith(("mean_", "median_"))
            }
        )
    report = Path(os.environ.get("RIEMANN_LEARNING_OUT", tmp_path)) / f"cpu_{backbone}.json"
    write_json(report, summary)
    figure_of(
        {"held-out z90": same, "held-out so3": rotated, "so3 resting": on_table},
        report.with_suffix(".png"),
    )
    print(json.dumps(summary))
    assert same["mean_geodesic"] < 0.10
    assert rotated["mean_geodesic"] < 0.15
