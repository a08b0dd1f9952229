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
