"""The reproduce command's presets and tables (the training and evaluation it calls are
tested in test_fit.py and test_rollout.py)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch

from riemann import reproduce
from riemann.evaluation.reports import aggregate, report_rows
from riemann.experiments import paper, reproduction
from riemann.experiments.paper_tables import write_tables
from riemann.experiments.presets import (
    NETWORK_ALONE,
    TaskPreset,
    policy_results,
    shipped_checkpoint,
)
from riemann.experiments.reproduction import retrain_stages, ship
from riemann.files import write_json
from riemann.sim import SETTINGS, STAGES, TASKS
from riemann.training.runs import FitRun


@pytest.mark.parametrize("policy", ["riemann", "pointnet2"])
@pytest.mark.parametrize("task", TASKS)
def test_every_task_has_a_preset_with_a_recipe_per_stage(task, policy):
    preset = TaskPreset.load(task, policy)
    assert set(preset.recipes) == set(STAGES[task])
    assert all(p.is_file() for recipes in preset.recipes.values() for p in recipes)
    assert preset.episodes >= 20 and preset.demo_episodes == 10
    # Every recipe of a stage is a --config, in order (the turn stage adds its direction).
    args = preset.fit_args(STAGES[task][-1], Path("data"))
    assert [a for a in args if a.endswith(".yaml")] == [
        str(p) for p in preset.recipes[STAGES[task][-1]]
    ]


def test_a_policy_without_recipes_in_the_preset_is_refused():
    with pytest.raises(ValueError, match="no recipes for policy 'pointnet3'.*riemann"):
        TaskPreset.load("mug_on_rack", "pointnet3")


def test_a_baseline_writes_under_its_own_results_folder():
    assert policy_results(Path("results"), "riemann") == Path("results")
    assert policy_results(Path("results"), "pointnet2") == Path("results/baselines/pointnet2")
    assert policy_results(Path("results"), NETWORK_ALONE) == Path("results/network_alone")


def test_a_stage_names_a_kind_of_recipe_or_its_files():
    """Three kinds for six stages: a place and a turn are what they change over the grasp."""
    from riemann.experiments.presets import _recipe_paths

    assert [p.name for p in _recipe_paths("grasp")] == ["grasp.yaml"]
    assert [p.name for p in _recipe_paths("place")] == ["grasp.yaml", "place.yaml"]
    assert [p.name for p in _recipe_paths("turn")] == ["grasp.yaml", "turn.yaml"]
    assert all(p.is_file() for k in ("grasp", "place", "turn") for p in _recipe_paths(k))
    stack = _recipe_paths(["conf/recipe/grasp.yaml", "conf/recipe/turn.yaml"])  # files too
    assert [p.name for p in stack] == ["grasp.yaml", "turn.yaml"]


def test_the_network_alone_row_follows_riemanns_and_costs_from_its_checkpoints(tmp_path):
    eps = [episode("T", 100_000, True, 0.1, predict_s=0.3), episode("T", 100_001, True, 0.2)]
    write_evaluation(tmp_path, "riemann", eps, "conf/recipe/grasp.yaml", turns=1, refined=["pick"])
    alone = [episode("T", 100_000, True, 0.4, predict_s=0.1), episode("T", 100_001, False, 0.6)]
    report = aggregate("mug_on_rack", {"pick": Net()}, ["T"], alone)
    report.update(episodes_per_setting=2, wall_s=6.0, turns={"pick": 1}, refined=[])
    write_json(tmp_path / "network_alone" / "eval" / "mug_on_rack" / "evaluation.json", report)
    t1, _, t2, t3 = (p.read_text() for p in write_tables(tmp_path))
    assert t1.index("| riemann (RiEMann) |") < t1.index(f"| {NETWORK_ALONE} (RiEMann) | 0.50")
    assert f"| mug_on_rack | {NETWORK_ALONE} (RiEMann) | pick | 0.500 (0.500) |" in t2
    # the same shipped checkpoint's recipe and training, its own turns, refinement and time
    assert f"| mug_on_rack | {NETWORK_ALONE} | pick | grasp | 1 | no | 0.075 |" in t3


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


def write_evaluation(
    results: Path,
    policy: str,
    episodes: list[dict],
    recipe: str,
    resumed: dict | None = None,
    turns: int | None = None,
    refined: list[str] | None = None,
) -> None:
    settings = sorted({e["setting"] for e in episodes}, key=["T", "NP"].index)
    report = aggregate("mug_on_rack", {"pick": Net()}, settings, episodes)
    report.update(episodes_per_setting=2, wall_s=12.0)
    if turns is not None:  # absent from reports written before the turns were recorded
        report["turns"] = turns
    if refined is not None:  # likewise for the refined stages
        report["refined"] = refined
    root = policy_results(results, policy)
    write_json(root / "eval" / "mug_on_rack" / "evaluation.json", report)
    write_json(
        shipped_checkpoint("mug_on_rack", "pick", root).with_suffix(".json"),
        {"recipe": recipe, "peak_rss_gb": 1.5, "train_s": 300.0, **(resumed or {})},
    )


def test_tables_put_our_cells_beside_the_papers(tmp_path):
    eps = [
        episode("T", 100_000, True, 0.1),
        episode("T", 100_001, False, 0.3),
        episode("NP", 100_000, True, 0.2),
        episode("NP", 100_001, True, 0.4),
    ]
    whole = {"resumed": True, "whole_training_timed": True}  # the clock went on counting
    write_evaluation(
        tmp_path, "riemann", eps, "conf/recipe/grasp.yaml", whole, turns=8, refined=["pick"]
    )
    baseline = [episode("T", 100_000, True, 0.5), episode("T", 100_001, True, 0.7)]
    recipes = "conf/recipe/pointnet2.yaml conf/recipe/turn.yaml"
    older = {"resumed": True, "fit_args": ["--trainer.max_epochs=5"]}  # before the clock
    write_evaluation(tmp_path, "pointnet2", baseline, recipes, older)
    t1, t1b, t2, t3 = (p.read_text() for p in write_tables(tmp_path))
    # T: 1 of 2, Wilson [0.09, 0.91]; NP: 2 of 2, [0.34, 1.00]; paper 1.00 and 0.95.
    ours = "| mug_on_rack | riemann (RiEMann) | 0.50 [0.09, 0.91] | 1.00 | - | 0.90 |"
    assert ours + " 1.00 [0.34, 1.00] | 0.95 |" in t1
    # The baseline's row follows RiEMann's, beside the paper's PerAct row (T 0.85, NP 0.70).
    assert (
        "| mug_on_rack | pointnet2 (PerAct) | 1.00 [0.34, 1.00] | 0.85 | - | 0.00 | - | 0.70 |"
        in t1
    )
    assert t1.index("riemann (RiEMann)") < t1.index("pointnet2 (PerAct)")
    # pick D_geo: T mean 0.2 (median 0.2), NP 0.3 (0.3); place acted by the expert: "-".
    riemann = "| mug_on_rack | riemann (RiEMann) |"
    assert riemann + " pick | 0.200 (0.200) | 0.053 | - | 0.066 | 0.300 (0.300) |" in t2
    assert riemann + " place | - | 0.053 |" in t2
    assert "| mug_on_rack | pointnet2 (PerAct) | pick | 0.600 (0.600) | 0.393 |" in t2
    assert "| mug_on_rack | riemann | pick | 1/2 | - | 2/2 | - | - |" in t1b  # T: 1 of 2 held
    assert "| mug_on_rack | riemann | place | 1/1 | - | 2/2 | - | - |" in t1b
    row = f"| 0.050 | {paper.PREDICT_SECONDS:.2f} | 1.50 |"
    assert "| mug_on_rack | riemann | pick | grasp | 8 | yes " + row in t3
    baseline = "| mug_on_rack | pointnet2 | pick | pointnet2+turn (+ --fit-arg) | 1 | no "
    assert baseline + row in t3
    # Training minutes over every resume; a run resumed from a checkpoint without a clock
    # timed only its own part and says so.
    assert "| 1.50 | 11 | 5.0 | 0.2 |" in t3
    assert "| 1.50 | 11 | 5.0 (resumed run only) | 0.2 |" in t3
    assert (tmp_path / "tables" / "table1_success.csv").exists()


def test_a_shipped_checkpoint_keeps_what_acting_needs_and_drops_the_optimizer(tmp_path):
    trained = {
        "state_dict": {"policy.w": torch.ones(3)},
        "policy_config": {"r1": 0.1},
        "demos": {"task": "mug_on_rack"},
        "optimizer_states": [{"state": {0: torch.ones(3)}}],
        "lr_schedulers": [{}],
        "loops": {},
        "callbacks": {},
    }
    torch.save(trained, tmp_path / "best.ckpt")
    ship(tmp_path / "best.ckpt", tmp_path / "shipped" / "pick.ckpt")
    shipped = torch.load(tmp_path / "shipped" / "pick.ckpt", weights_only=True)
    assert set(shipped) == {"state_dict", "policy_config", "demos"}
    assert torch.equal(shipped["state_dict"]["policy.w"], torch.ones(3))


def test_the_evaluation_rows_show_a_dash_for_a_stage_no_episode_reached():
    report = aggregate("mug_on_rack", {"pick": Net()}, ["T"], [episode("T", 100_000, False, 0.3)])
    header, [row] = report_rows(report)
    cell = dict(zip(header, row, strict=True))
    assert (cell["pick D_geo mean"], cell["pick D_geo median"]) == ("0.300", "0.300")
    assert (cell["place D_geo mean"], cell["place D_geo median"]) == ("-", "-")


def test_retrain_names_stages_and_refuses_one_the_task_lacks():
    preset = TaskPreset.load("plane_on_shelf")
    assert retrain_stages(preset, None) == set()  # no --retrain
    assert retrain_stages(preset, []) == {"pick", "place"}  # --retrain alone: every stage
    assert retrain_stages(preset, ["place"]) == {"place"}
    with pytest.raises(ValueError, match="plane_on_shelf has no stage turn; expected one of pick"):
        retrain_stages(preset, ["turn"])


def test_retrain_of_a_stage_unknown_to_one_task_stops_before_any_work(monkeypatch, capsys):
    monkeypatch.setattr(reproduce, "reproduce_task", lambda *a, **k: pytest.fail("trained"))
    with pytest.raises(SystemExit):
        reproduce.main(["--task", "all", "--retrain", "place"])
    assert "turn_faucet has no stage place" in capsys.readouterr().err


def test_retraining_a_shipped_stage_starts_afresh_and_the_others_stay_shipped(
    tmp_path, monkeypatch
):
    """A finished old run under the work folder would be resumed as it is, not retrained."""
    fits = []

    def fake_fit(args, root):
        assert not (root / "checkpoints" / "last.ckpt").exists(), "the old run was kept"
        (root / "checkpoints").mkdir(parents=True)
        torch.save({"state_dict": {"w": torch.zeros(1)}}, root / "checkpoints" / "best.ckpt")
        fits.append(root.name)
        return FitRun(root, root / "checkpoints" / "best.ckpt", 1.0, 0.5, False, True)

    monkeypatch.setattr(reproduction, "fit_in_subprocess", fake_fit)
    preset, work, results = TaskPreset.load("plane_on_shelf"), tmp_path / "work", tmp_path
    for stage in ("pick", "place"):
        reproduction.train_stage(preset, stage, tmp_path / "data", work, results)
        (work / preset.task / stage / "checkpoints" / "last.ckpt").write_bytes(b"old run")
    assert fits == ["pick", "place"]
    for stage in ("pick", "place"):
        reproduction.train_stage(preset, stage, tmp_path / "data", work, results, stage == "place")
    assert fits == ["pick", "place", "place"]
    assert (work / preset.task / "pick" / "checkpoints" / "last.ckpt").exists()


def _shipped_mug_results(tmp_path: Path) -> Path:
    """A results folder holding the shipped mug_on_rack stages (copies)."""
    results = tmp_path / "results"
    for stage in STAGES["mug_on_rack"]:
        source = shipped_checkpoint("mug_on_rack", stage)
        target = shipped_checkpoint("mug_on_rack", stage, results)
        target.parent.mkdir(parents=True, exist_ok=True)
        for suffix in (".ckpt", ".json"):
            shutil.copy(source.with_suffix(suffix), target.with_suffix(suffix))
    return results


def test_reproduce_refuses_a_users_mesh_the_expert_cannot_use(tmp_path, capsys):
    import trimesh

    from riemann.reproduce import main

    results = _shipped_mug_results(tmp_path)
    args = ["--task", "mug_on_rack", "--results", str(results), "--episodes", "1"]
    box = tmp_path / "box.obj"  # mug-sized, but solid: no handle hole
    trimesh.creation.box(extents=(0.1, 0.1, 0.12)).export(box)
    for mesh, why in (
        (box, "box.obj: mug: no handle hole found"),
        (tmp_path / "no.obj", "no such file"),
    ):
        with pytest.raises(SystemExit) as stop:
            main([*args, "--user-mesh", str(mesh)])
        assert stop.value.code == 2 and why in capsys.readouterr().err
    assert not (results / "user_mesh" / "box").exists()


@pytest.mark.slow
def test_reproduce_evaluates_a_users_mesh_apart_from_the_tables(tmp_path):
    """Minutes: one episode of each setting with the shipped stages."""
    from riemann.assets.mug import TRAIN_MUGS, mug_parts
    from riemann.assets.parts import write_parts_obj
    from riemann.reproduce import main

    results = _shipped_mug_results(tmp_path)
    mug = tmp_path / "my_mug.obj"
    write_parts_obj(mug_parts(TRAIN_MUGS["blue"]), str(mug))
    args = ["--task", "mug_on_rack", "--results", str(results), "--episodes", "1"]
    assert main([*args, "--user-mesh", str(mug)]) == 0
    report = json.loads(
        (results / "user_mesh" / "my_mug" / "eval" / "mug_on_rack" / "evaluation.json").read_text()
    )
    assert report["env_options"] == {"user_mesh": str(mug)}
    assert all(report["settings"][s]["episodes"] == 1 for s in SETTINGS)
    assert not (results / "tables").exists() and not (results / "eval").exists()
