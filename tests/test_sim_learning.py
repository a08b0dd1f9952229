"""Slow: the embedded default learns the simulated mug pick from 10 demonstrations.

``python -m riemann.fit`` with no arguments but the output folders: 10 simulated T demos
(seeds 0-9), validated on 5 NP demos, then held-out T and NP demos (seeds 1000-1004) scored
offline, and the best checkpoint in physics on 5 test episodes of T with the policy picking.
Minutes on a 2-core CPU. ``RIEMANN_SIM_LEARNING_OUT`` keeps the summary JSON.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from riemann.evaluation.offline import evaluate_demos
from riemann.evaluation.physics import evaluate_in_physics
from riemann.files import write_json
from riemann.fit import main
from riemann.policy import RiEMannPolicy
from riemann.sim.recording import generate

HELD_OUT_SEED = 1000
# Stated accuracy: the same recipe and seeds in `python -m riemann.reproduce` gave 0.125 on
# its validation demos (T seeds 10-14) at the best epoch.
THRESHOLD_T = 0.3


@pytest.mark.slow
def test_embedded_default_learns_the_simulated_mug_pick(tmp_path):
    data, out = tmp_path / "data", tmp_path / "fit"
    cli = main(
        [
            f"--data.root={data}",
            f"--trainer.default_root_dir={out}",
            "--trainer.enable_progress_bar=false",
        ]
    )
    best = Path(cli.trainer.checkpoint_callback.best_model_path)
    policy = RiEMannPolicy.load(best)
    summary = {}
    for setting in ("T", "NP"):
        generate("mug_on_rack", setting, 5, HELD_OUT_SEED, data / "held_out", skip_existing=True)
        r = evaluate_demos(policy, data / "held_out" / "mug_on_rack" / "pick" / setting)
        summary[setting] = {k: v for k, v in r.items() if k.startswith(("mean_", "median_"))}
    physics = evaluate_in_physics("mug_on_rack", {"pick": best}, ["T"], 5)
    summary["physics_T"] = physics["settings"]["T"]
    out_dir = Path(os.environ.get("RIEMANN_SIM_LEARNING_OUT", tmp_path))
    write_json(out_dir / "embedded_default.json", summary)
    print(json.dumps(summary, indent=1))
    assert summary["T"]["mean_geodesic"] < THRESHOLD_T
    assert physics["settings"]["T"]["stages"]["pick"]["succeeded"] >= 4
