"""The reproduce command's presets and tables (the training and evaluation it calls are
tested in test_fit.py and test_rollout.py)."""

from __future__ import annotations

import pytest

from riemann import paper
from riemann.files import write_json
from riemann.reproduce import TaskPreset, shipped_checkpoint, write_tables
from riemann.rollout import aggregate
from riemann.sim import STAGES, TASKS


@pytest.mark.parametrize("task", TASKS)
def test_every_task_has_a_preset_with_a_recipe_per_stage(task):
    preset = TaskPreset.load(task)
    assert set(preset.recipes) == set(STAGES[task])
    assert all(p.is_file() for p in preset.recipes.values())
    assert preset.episodes >= 20 and preset.demo_episodes == 10


def episode(setting, seed, success, pick_error, predict_s=0.05):
    stages = [
        {
            "stage": "pick",
            "success": success,
            "geodesic": pick_error,
            "translation_error": pick_error / 2,
            "rotation_error_deg": 1.0,
        }
    ]
    if success:
        stages.append(
            {
                "stage": "place",
                "success": True,
                "geodesic": 0.0,
                "translation_error": 0.0,
                "rotation_error_deg": 0.0,
            }
        )
    return {
        "setting": setting,
        "seed": seed,
        "success": success,
        "stages": stages,
        "reason": "" if success else "pick: missed grasp: the object rose 0.1 cm",
        "predict_s": {"pick": [predict_s]},
        "wall_s": 3.0,
    }


class Net:
    path = "results/checkpoints/mug_on_rack/pick.ckpt"


def test_tables_put_our_cells_beside_the_papers(tmp_path):
    eps = [
        episode("T", 100_000, True, 0.1),
        episode("T", 100_001, False, 0.3),
        episode("NP", 100_000, True, 0.2),
        episode("NP", 100_001, True, 0.4),
    ]
    report = aggregate("mug_on_rack", {"pick": Net()}, ["T", "NP"], eps)
    report.update(episodes_per_setting=2, wall_s=12.0)
    write_json(tmp_path / "eval" / "mug_on_rack" / "evaluation.json", report)
    write_json(
        shipped_checkpoint("mug_on_rack", "pick", tmp_path).with_suffix(".json"),
        {"recipe": "conf/recipe/sim_pick.yaml", "peak_rss_gb": 1.5, "train_s": 300.0},
    )
    t1, t1b, t2, t3 = (p.read_text() for p in write_tables(tmp_path))
    # T: 1 of 2, Wilson [0.09, 0.91]; NP: 2 of 2, [0.34, 1.00]; paper 1.00 and 0.95.
    assert "| mug_on_rack | 0.50 [0.09, 0.91] | 1.00 | - | 0.90 | 1.00 [0.34, 1.00] | 0.95 |" in t1
    # pick D_geo: T mean 0.2 (median 0.2), NP 0.3 (0.3); place acted by the expert: "-".
    assert "| mug_on_rack | pick | 0.200 (0.200) | 0.053 | - | 0.066 | 0.300 (0.300) |" in t2
    assert "| mug_on_rack | place | - | 0.053 |" in t2
    assert "| mug_on_rack | pick | 1/2 | - | 2/2 | - | - |" in t1b  # T: 1 of 2 picks held
    assert "| mug_on_rack | place | 1/1 | - | 2/2 | - | - |" in t1b
    assert f"| mug_on_rack | pick | sim_pick | 0.050 | {paper.PREDICT_SECONDS:.2f} | 1.50 |" in t3
    assert (tmp_path / "tables" / "table1_success.csv").exists()
