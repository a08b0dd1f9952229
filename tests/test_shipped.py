"""The trained checkpoints shipped in results/checkpoints/ load, act, and (slow) reproduce
their Table 1 row through the public API alone, on seeds that are in no table."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from riemann import PolicyConfig, RiEMannPolicy
from riemann.evaluation.physics import evaluate_in_physics
from riemann.experiments.presets import TaskPreset
from riemann.fit import main as fit_main
from riemann.fit import preprocess_of
from riemann.metrics import wilson_interval
from riemann.sim import STAGES, TASKS, make

RESULTS = Path(__file__).resolve().parent.parent / "results"
UNSEEN_SEED = 300_000  # the tables use 100 000 on; demonstrations 0 to 99 999
PICK_GEODESIC_LIMIT = 0.4  # the shipped pick: 0.167 on its 5 held-out T demos, 0.164 here


def shipped(task: str, stage: str) -> Path:
    return RESULTS / "checkpoints" / task / f"{stage}.ckpt"


@pytest.mark.parametrize(("task", "stage"), [(t, s) for t in TASKS for s in STAGES[t]])
def test_every_stage_ships_a_checkpoint_that_loads_and_predicts(task, stage):
    policy = RiEMannPolicy.load(shipped(task, stage))
    rng = np.random.default_rng(0)
    out = policy.predict(rng.uniform(-0.3, 0.3, (2000, 3)), rng.random((2000, 3)))
    R = out["pose"][:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-5) and np.linalg.det(R) > 0
    assert (out["direction"] is not None) == (stage == "turn")
    # The tables were made with phi read near its peak, as the sim preset now trains.
    sim_preset = PolicyConfig.from_yaml("conf/model/sim.yaml")
    assert policy.config.saliency_peak == sim_preset.saliency_peak


def _recipe_chain_preprocess(task: str, stage: str, capsys) -> dict:
    """The pre-processing ``riemann.fit`` trains ``stage`` with, as the preset calls it."""
    with pytest.raises(SystemExit):
        fit_main([*TaskPreset.load(task).fit_args(stage, Path("data")), "--print_config"])
    model = yaml.safe_load(capsys.readouterr().out)["model"]
    return preprocess_of(model["model_config"], model["model_overrides"])


@pytest.mark.parametrize(("task", "stage"), [(t, s) for t in TASKS for s in STAGES[t]])
def test_every_shipped_stage_sees_the_clouds_its_preset_trains_on(task, stage, capsys):
    """A recipe that changes the pre-processing (the mug place keeps every voxel) must
    come with a checkpoint trained on it, or the table was made with another one."""
    policy = RiEMannPolicy.load(shipped(task, stage))
    shipped_preprocess = json.loads(json.dumps(policy.config.to_dict()["preprocess"]))
    trained_on = _recipe_chain_preprocess(task, stage, capsys)
    assert shipped_preprocess == json.loads(json.dumps(trained_on))


def test_a_shipped_checkpoint_acts_in_physics(tmp_path):
    report = evaluate_in_physics(
        "mug_on_rack",
        {"pick": shipped("mug_on_rack", "pick")},
        ["T"],
        2,
        seed=UNSEEN_SEED,
        out=tmp_path,
    )
    pick = report["settings"]["T"]["stages"]["pick"]
    assert pick["acted_by"] == "network" and pick["reached"] == 2
    assert pick["geodesic"]["mean"] < PICK_GEODESIC_LIMIT


def run_public_api(task: str, setting: str, seed: int) -> bool:
    """One episode with nothing but RiEMannPolicy.load, riemann.sim.make and execute, each
    prediction with the checkpoint's defaults (the settings its table row was made with)
    and the hand's pose and points, which a robot knows."""
    policies = {s: RiEMannPolicy.load(shipped(task, s)) for s in STAGES[task]}
    env = make(task, setting, seed)
    for stage in env.stages:
        policy = policies[stage]
        cloud = env.observe_labelled()
        hand = {"tcp_pose": env.tcp_pose(), "hand_mask": np.isin(cloud.ids, list(env.hand_ids()))}
        out = policy.predict(cloud.xyz, cloud.rgb, **hand)
        direction = out["direction"]
        if stage == "turn":

            def direction(xyz, rgb, policy=policy):  # re-predicted at every control step
                return policy.predict(xyz, rgb)["direction"]

        if not env.execute(stage, out["pose"], direction)["success"]:
            return False
    return True


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_shipped_checkpoints_reproduce_their_table1_cell_on_unseen_seeds(task, tmp_path):
    table = json.loads((RESULTS / "eval" / task / "evaluation.json").read_text())["settings"]["T"]
    seeds = range(UNSEEN_SEED, UNSEEN_SEED + 20)
    api = [run_public_api(task, "T", k) for k in seeds]
    checkpoints = {s: shipped(task, s) for s in STAGES[task]}
    evaluate_in_physics(task, checkpoints, ["T"], len(seeds), seed=seeds[0], out=tmp_path)
    logged = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    evaluation = [e["success"] for e in sorted(logged, key=lambda e: e["seed"])]
    # The API and the evaluation are one policy in one deterministic simulator: the same
    # outcome in every episode, not only similar rates.
    assert api == evaluation, [k for k, a, e in zip(seeds, api, evaluation, strict=True) if a != e]
    wins = sum(api)
    lo, hi = wilson_interval(wins, len(seeds))
    n = len(seeds)
    print(f"{task} T through the public API, seeds {seeds[0]}+: {wins}/{n} [{lo:.2f}, {hi:.2f}]")
    # The table's rate and this one are draws of one policy's success rate on two seed
    # sets: their 95 % intervals overlap unless the shipped files are not the table's.
    assert lo <= table["wilson95"][1] and table["wilson95"][0] <= hi, (wins, table)
