"""The one episode loop with the expert, a perturbed expert and a stand-in network."""

from __future__ import annotations

import numpy as np
import pytest

from riemann.sim import TEST_SEED_START, make
from riemann.sim.runner import (
    Action,
    ClosedLoopDirection,
    Expert,
    Observation,
    PerturbedExpert,
    run_episode,
)

SEED = TEST_SEED_START + 7


def test_expert_succeeds_in_every_stage_with_zero_error():
    env = make("mug_on_rack", "T", SEED)
    seen = []
    result = run_episode(env, Expert(env), lambda stage, obs, target, action: seen.append(stage))
    assert result.success and result.reason == ""
    assert seen == ["pick", "place"] == [s.stage for s in result.stages]
    for s in result.stages:
        assert s.success and s.geodesic == pytest.approx(0, abs=1e-9)
        assert s.observe_s is None  # the expert reads the simulator: nothing was rendered


def test_a_failed_stage_ends_the_episode_and_its_error_is_measured():
    env = make("mug_on_rack", "T", SEED)
    result = run_episode(env, PerturbedExpert(env, "pick", "3cm", np.random.default_rng(0)))
    pick = result.stages[0]
    assert pick.translation_error == pytest.approx(0.03)
    assert pick.rotation_error_deg == pytest.approx(0, abs=1e-6)
    assert pick.geodesic == pytest.approx(0.03)
    if not result.success:
        assert result.reason.startswith("pick: ") and len(result.stages) == 1


class CloudReader:
    """A stand-in network: reads the stage's cloud, answers with the expert's target
    (for the direction, the expert's, but only after seeing a fresh cloud each step)."""

    def __init__(self, env):
        self.env, self.clouds = env, []

    def act(self, stage: str, observation: Observation) -> Action:
        self.clouds.append(observation.xyz.shape)
        target = self.env.expert(stage)
        if stage not in self.env.direction_stages:
            return Action(target["pose"])

        def read(xyz, rgb):
            self.clouds.append(xyz.shape)
            return self.env.expert_direction()

        return Action(target["pose"], ClosedLoopDirection(read, target["direction"]))


def test_a_closed_loop_policy_sees_a_fresh_cloud_at_every_control_step():
    env = make("turn_faucet", "T", SEED)
    policy = CloudReader(env)
    result = run_episode(env, policy)
    assert result.success, result.reason
    grasp, turn = result.stages
    assert grasp.observe_s is not None and grasp.observe_s > 0
    assert turn.direction_error_deg == pytest.approx(0, abs=1e-6)
    assert len(policy.clouds) >= 2 + 3 and set(policy.clouds) == {(8192, 3)}


class OtherSpoke(Expert):
    """The expert, but pushing the cross handle's opposite spoke."""

    def act(self, stage: str, observation: Observation) -> Action:
        if stage == "grasp":
            return Action(self.env.expert("grasp")["equivalent"][2])
        return super().act(stage, observation)


def test_any_spoke_of_a_cross_handle_is_a_success_with_zero_error():
    env = make("turn_faucet", "NI", TEST_SEED_START)
    assert env.task.params.design == "cross" and len(env.expert("grasp")["equivalent"]) == 4
    result = run_episode(env, OtherSpoke(env))
    assert result.success, result.reason
    grasp, turn = result.stages
    assert grasp.geodesic == pytest.approx(0, abs=1e-9)  # to the nearest spoke's push pose
    assert turn.direction_error_deg == pytest.approx(0, abs=1e-6)
    one_lever = make("turn_faucet", "T", SEED).expert("grasp")["equivalent"]
    assert len(one_lever) == 1


def test_the_place_observation_shows_the_hand_and_the_mug_it_holds():
    """After the pick, the hand's points are told apart and the shipped pick's template,
    registered on the rest at the hand's pose, finds how the mug sits in the hand."""
    from riemann.geometry import geodesic_distance
    from riemann.policy import RiEMannPolicy
    from riemann.policy.registration import HELD_MAX_ANGLE_DEG

    env = make("mug_on_rack", "T", SEED)
    assert env.holds == {"place": "pick"}
    assert env.execute("pick", env.expert("pick")["pose"])["success"]
    observation = Observation(env)
    hand, tcp = observation.hand_mask, observation.tcp_pose
    assert np.array_equal(tcp, env.task.gripper.tcp_pose())
    assert hand.sum() > 100
    assert np.linalg.norm(observation.xyz[hand] - tcp[:3, 3], axis=1).max() < 0.2
    template = RiEMannPolicy.load("results/checkpoints/mug_on_rack/pick.ckpt").template
    held = template.refine(observation.xyz[~hand], tcp, HELD_MAX_ANGLE_DEG)
    grasp = env.task.target_pose() @ env.task.grasp()  # where the demos' hand was on it
    # The mug slipped (D_geo 0.022 from the hand); registered, it is 0.002 off.
    assert held.accepted and geodesic_distance(tcp, grasp) > 0.015
    assert geodesic_distance(held.pose, grasp) < 0.005
