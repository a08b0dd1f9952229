"""Slow: the expert's own actions succeed in at least 19 of 20 test episodes everywhere,
and perturbed actions fail in most (the full table: ``python -m riemann.sim.oracle``)."""

from __future__ import annotations

import numpy as np
import pytest

from riemann.sim import SETTINGS, TASKS, TEST_SEED_START, make
from riemann.sim.runner import Expert, PerturbedExpert, run_episode

SEEDS = range(TEST_SEED_START, TEST_SEED_START + 20)


@pytest.mark.slow
@pytest.mark.parametrize("setting", SETTINGS)
@pytest.mark.parametrize("task", TASKS)
def test_expert_succeeds_in_19_of_20_episodes(task, setting):
    results = []
    for seed in SEEDS:
        env = make(task, setting, seed)
        results.append(run_episode(env, Expert(env)))
    wins = sum(r.success for r in results)
    assert wins >= 19, [r.reason for r in results if not r.success]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["3cm", "30deg"])
@pytest.mark.parametrize("task", TASKS)
def test_perturbed_actions_mostly_fail(task, kind):
    rng = np.random.default_rng([TASKS.index(task), len(kind), len("all")])  # as the oracle
    fails = 0
    for seed in SEEDS:
        env = make(task, "T", seed)
        fails += not run_episode(env, PerturbedExpert(env, "all", kind, rng)).success
    assert fails > len(SEEDS) / 2


def test_a_run_of_some_tasks_keeps_the_other_tasks_rows(tmp_path):
    """``--tasks turn_faucet`` replaces the faucet's rows and keeps the mug's; rows of
    another episode count are not mixed in."""
    from riemann.files import write_json
    from riemann.sim.oracle import merged

    old = {
        "episodes": 20,
        "perturbed_episodes": 20,
        "oracle": {"mug_on_rack": {"T": 1}, "turn_faucet": {"T": 2}},
        "perturbed": {"mug_on_rack": {"pick": 1}, "turn_faucet": {"grasp": 2}},
    }
    write_json(tmp_path / "oracle.json", old)
    new = {
        "episodes": 20,
        "perturbed_episodes": 20,
        "oracle": {"turn_faucet": {"T": 3}},
        "perturbed": {"turn_faucet": {"grasp": 3}},
    }
    out = merged(tmp_path / "oracle.json", dict(new))
    assert out["oracle"] == {"mug_on_rack": {"T": 1}, "turn_faucet": {"T": 3}}
    assert out["perturbed"] == {"mug_on_rack": {"pick": 1}, "turn_faucet": {"grasp": 3}}
    assert merged(tmp_path / "oracle.json", {**new, "episodes": 5})["oracle"] == new["oracle"]
