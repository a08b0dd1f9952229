"""Trained policies in physics: checkpoint and seed checks, the evaluation report, resuming."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from riemann import evaluate
from riemann.evaluation.networks import CheckpointError, NetworkPolicy, load_stage_networks
from riemann.evaluation.physics import evaluate_in_physics
from riemann.policy.settings import PredictionSettings
from riemann.sim import TEST_SEED_START
from riemann.training.module import RiEMannModule, _plain

TINY = {
    "saliency": {"layers": 1, "max_degree": 1, "channels": 4},
    "translation": {"layers": 1, "max_degree": 1, "channels": 4},
    "orientation": {"layers": 1, "max_degree": 1, "channels": 4},
    "r1": 0.15,
    "preprocess": {"max_points": 512},
}


def write_checkpoint(path, demos=None, **overrides):
    """An untrained policy saved the way a training checkpoint is."""
    module = RiEMannModule(model_overrides={**TINY, **overrides})
    ckpt = {
        "state_dict": module.state_dict(),
        "policy_config": _plain(module.policy.config.to_dict()),
    }
    if demos is not None:
        ckpt["demos"] = demos
    torch.save(ckpt, path)
    return path


@pytest.fixture(scope="module")
def pick_checkpoint(tmp_path_factory):
    demos = {"task": "mug_on_rack", "stage": "pick", "setting": "T", "seeds": list(range(10))}
    return write_checkpoint(tmp_path_factory.mktemp("ckpt") / "pick.ckpt", demos)


def test_bad_checkpoints_are_refused_with_the_file_named(tmp_path, pick_checkpoint):
    junk = tmp_path / "junk.ckpt"
    junk.write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="junk.ckpt: not a RiEMann training checkpoint"):
        load_stage_networks("mug_on_rack", {"pick": junk})
    with pytest.raises(CheckpointError, match="missing.ckpt: no such checkpoint file"):
        load_stage_networks("mug_on_rack", {"pick": tmp_path / "missing.ckpt"})
    with pytest.raises(CheckpointError, match="mug_on_rack has no stage 'grasp'"):
        load_stage_networks("mug_on_rack", {"grasp": pick_checkpoint})
    with pytest.raises(CheckpointError, match="trained on mug_on_rack/pick demonstrations"):
        load_stage_networks("mug_on_rack", {"place": pick_checkpoint})
    turn = write_checkpoint(tmp_path / "turn.ckpt")  # predicts no direction
    with pytest.raises(CheckpointError, match="turn.ckpt: stage 'turn' of turn_faucet needs"):
        load_stage_networks("turn_faucet", {"turn": turn})


def test_test_seeds_must_be_scenes_the_policy_never_saw(tmp_path, pick_checkpoint):
    with pytest.raises(ValueError, match="test seeds must be at least 100000"):
        evaluate_in_physics(
            "mug_on_rack", {"pick": pick_checkpoint}, ["T"], 2, seed=5, out=tmp_path / "eval"
        )
    seen = write_checkpoint(
        tmp_path / "seen.ckpt",
        {"task": "mug_on_rack", "stage": "pick", "seeds": [TEST_SEED_START + 1]},
    )
    with pytest.raises(ValueError, match="trained on the scenes of seeds \\[100001\\]"):
        evaluate_in_physics("mug_on_rack", {"pick": seen}, ["T"], 2, out=tmp_path / "eval")
    assert not (tmp_path / "eval").exists()  # nothing written on bad input


def test_cli_answers_bad_input_with_a_message_and_status_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        evaluate.main(
            [
                "--task",
                "mug_on_rack",
                "--checkpoints",
                f"pick={tmp_path / 'x.ckpt'}",
                "--out",
                str(tmp_path / "eval"),
            ]
        )
    assert stop.value.code == 2 and "x.ckpt: no such checkpoint file" in capsys.readouterr().err
    with pytest.raises(ValueError, match="STAGE=CKPT"):
        evaluate.parse_checkpoints(["pick.ckpt"])


def test_a_user_mesh_the_expert_cannot_read_is_refused_with_the_file_and_what_is_missing(
    tmp_path, capsys, pick_checkpoint
):
    import trimesh

    box = tmp_path / "box.obj"  # mug-sized, but solid: no handle hole
    trimesh.creation.box(extents=(0.1, 0.1, 0.12)).export(box)
    args = ["--task", "mug_on_rack", "--checkpoints", f"pick={pick_checkpoint}", "--episodes", "1"]
    for mesh, why in (
        (box, "box.obj: mug: no handle hole found"),
        (tmp_path / "no.obj", "no.obj: no such mesh file"),
    ):
        with pytest.raises(SystemExit) as stop:
            evaluate.main([*args, "--user-mesh", str(mesh), "--out", str(tmp_path / "eval")])
        assert stop.value.code == 2 and why in capsys.readouterr().err
    assert not (tmp_path / "eval").exists()


def test_a_new_version_of_the_task_other_turns_or_refined_stages_do_not_resume_old_episodes(
    monkeypatch, pick_checkpoint
):
    from riemann.evaluation.episodes import evaluation_fingerprint
    from riemann.sim.tasks import TASK_CLASSES

    networks = load_stage_networks("mug_on_rack", {"pick": pick_checkpoint})
    one, eight = {"pick": 1}, {"pick": 8}
    before = evaluation_fingerprint("mug_on_rack", networks, 8192, {}, one, [])
    assert evaluation_fingerprint("mug_on_rack", networks, 8192, {}, eight, []) != before
    assert evaluation_fingerprint("mug_on_rack", networks, 8192, {}, one, ["pick"]) != before
    mixed = evaluation_fingerprint("mug_on_rack", networks, 8192, {}, {"pick": 8, "place": 1}, [])
    assert mixed not in (
        before,
        evaluation_fingerprint("mug_on_rack", networks, 8192, {}, eight, []),
    )
    mug = TASK_CLASSES["mug_on_rack"]
    monkeypatch.setattr(mug, "version", mug.version + 1)
    assert evaluation_fingerprint("mug_on_rack", networks, 8192, {}, one, []) != before


class CountingTurns:
    """A stand-in network that records the turns and the refinement of each prediction."""

    held_template = None  # its stages start with an empty hand
    settings = PredictionSettings()

    def __init__(self, direction):
        self.direction, self.turns, self.refined = direction, [], []

    def predict(self, xyz, rgb, turns=None, refine=None, modes=None):
        self.turns.append(turns)
        self.refined.append(refine)
        return {"pose": np.eye(4), "direction": self.direction, "saliency_point": np.zeros(3)}


def test_a_stage_averages_its_first_prediction_and_the_closed_loop_rereads_one_turn():
    """The first prediction of a stage takes the turns, and the refinement when the stage
    is among ``refine``; the closed loop's re-reads take neither."""
    for refine, first_turn_refined in ((["place"], False), (None, True)):
        turner, placer = CountingTurns(np.array([0.0, 0.0, 1.0])), CountingTurns(None)
        policy = NetworkPolicy({"turn": turner, "place": placer}, turns=8, refine=refine)
        observation = SimpleNamespace(xyz=np.zeros((5, 3)), rgb=np.zeros((5, 3)))
        policy.act("place", observation)
        action = policy.act("turn", observation)
        action.direction(observation.xyz, observation.rgb)
        action.direction(observation.xyz, observation.rgb)
        assert placer.turns == [8] and turner.turns == [8, 1, 1]
        assert placer.refined == [True]
        assert turner.refined == [first_turn_refined, False, False]
        assert [len(v) for v in policy.predict_s.values()] == [3, 1]


def test_a_bad_turn_count_is_refused_before_any_episode(tmp_path, pick_checkpoint):
    with pytest.raises(ValueError, match="turns must be at least 1"):
        evaluate_in_physics(
            "mug_on_rack", {"pick": pick_checkpoint}, ["T"], 1, out=tmp_path / "e", turns=0
        )
    assert not (tmp_path / "e").exists()


def test_evaluation_writes_its_report_and_resumes(tmp_path, pick_checkpoint):
    out = tmp_path / "eval"
    out.mkdir()
    stale = {"fingerprint": "other checkpoints", "setting": "T", "seed": TEST_SEED_START}
    (out / "episodes.jsonl").write_text(json.dumps(stale) + "\n" + '{"cut by a ki')
    report = evaluate_in_physics(
        "mug_on_rack", {"pick": pick_checkpoint}, ["T"], 2, out=out, figures=tmp_path / "fig"
    )
    t = report["settings"]["T"]
    assert t["episodes"] == 2 and 0 <= t["successes"] <= 2
    assert t["stages"]["pick"]["acted_by"] == "network" and t["stages"]["pick"]["reached"] == 2
    assert t["stages"]["place"]["acted_by"] == "expert"
    assert t["stages"]["pick"]["predict_s"]["n"] == t["predict_s"]["n"] == 2
    assert t["wilson95"][0] <= t["success_rate"] <= t["wilson95"][1]
    assert sum(t["failures"].values()) == 2 - t["successes"]
    assert (tmp_path / "fig" / "mug_on_rack_T.png").stat().st_size > 10_000
    for name in ("evaluation.json", "evaluation.csv", "evaluation.md"):
        assert (out / name).exists()
    assert "| T | " in (out / "evaluation.md").read_text()
    lines = (out / "episodes.jsonl").read_text().splitlines()
    # this evaluation's episodes only: another's and a cut line are dropped, not run for
    assert [json.loads(x)["seed"] for x in lines] == [TEST_SEED_START, TEST_SEED_START + 1]
    assert stale["fingerprint"] not in {json.loads(x)["fingerprint"] for x in lines}

    again = evaluate_in_physics("mug_on_rack", {"pick": pick_checkpoint}, ["T"], 3, out=out)
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 3  # the two finished episodes were not run again
    assert again["settings"]["T"]["episodes"] == 3


def test_a_seed_with_no_feasible_layout_is_replaced_by_the_next_past_the_range(
    tmp_path, monkeypatch, pick_checkpoint
):
    """Every row keeps its episode count: the seed is recorded as infeasible (a rerun does
    not build it again) and the first seed past the range runs instead."""
    from riemann.evaluation import episodes
    from riemann.sim import InfeasibleLayout

    bad, real_make, built = TEST_SEED_START + 1, episodes.make, []

    def make(task, setting, seed, **options):
        built.append(seed)
        if seed == bad:
            raise InfeasibleLayout(f"{task}/{setting} seed {seed}: no feasible layout")
        return real_make(task, setting, seed, **options)

    monkeypatch.setattr(episodes, "make", make)
    out = tmp_path / "eval"
    report = evaluate_in_physics("mug_on_rack", {"pick": pick_checkpoint}, ["T"], 2, out=out)
    assert report["settings"]["T"]["seeds"] == [TEST_SEED_START, TEST_SEED_START + 2]
    assert report["replaced"] == {"T": [bad]} and report["settings"]["T"]["episodes"] == 2
    assert "seed 100001 has no feasible layout" in (out / "evaluation.md").read_text()
    built.clear()
    evaluate_in_physics("mug_on_rack", {"pick": pick_checkpoint}, ["T"], 2, out=out)
    assert built == []  # all three records resumed, the infeasible one too


def test_a_row_with_too_few_feasible_seeds_fails_naming_the_last_reason():
    from riemann.evaluation.episodes import episode_seeds

    records = {}
    with pytest.raises(RuntimeError, match="only 1 of the 4 seeds from 5.*seed 8: none"):
        list(
            episode_seeds(
                "NP",
                range(5, 7),
                records,
                lambda s, k: {"infeasible": f"seed {k}: none"} if k != 6 else {},
            )
        )
