"""Trained networks as the simulator runner's policies, one checkpoint per stage.

:func:`load_stage_networks` loads and checks a checkpoint per stage (every error names the
file); :class:`NetworkPolicy` puts them behind the runner's policy protocol
(:class:`riemann.sim.runner.Policy`), the expert acting in the stages without one; a stage's
first prediction is made with its checkpoint's settings (:func:`stage_settings`). This is
where the policy and the simulator meet: neither imports the other.
"""

from __future__ import annotations

import hashlib
import io
import time
from collections.abc import Collection, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from riemann.policy import ScenePolicy, policy_from_checkpoint
from riemann.policy.settings import PredictionSettings
from riemann.sim import DEMO_SEEDS, STAGES, TASKS, TEST_SEED_START
from riemann.sim.runner import Action, ClosedLoopDirection, Observation, Policy
from riemann.sim.tasks import TASK_CLASSES


class CheckpointError(ValueError):
    """A checkpoint that cannot act in the stage it was given for."""


@dataclass
class StageNetwork:
    """A trained policy for one stage and where it came from."""

    policy: ScenePolicy
    path: Path
    fingerprint: str  # of the checkpoint file's bytes
    demos: dict[str, Any] = field(default_factory=dict)  # what it was trained on, if recorded


def load_stage_networks(task: str, checkpoints: dict[str, str | Path]) -> dict[str, StageNetwork]:
    """Load and check one checkpoint per stage of ``task``; every error names the file.

    Checked before anything runs: the task and stage exist, the file is a RiEMann
    checkpoint, a stage that moves along a direction gets a policy that predicts one, and
    a checkpoint that recorded its demonstrations was trained on this task and stage.
    """
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {', '.join(TASKS)}")
    direction_stages = TASK_CLASSES[task].direction_stages
    out = {}
    for stage, path in checkpoints.items():
        path = Path(path)
        if stage not in STAGES[task]:
            raise CheckpointError(
                f"{path}: {task} has no stage {stage!r}; expected one of {', '.join(STAGES[task])}"
            )
        if not path.is_file():
            raise CheckpointError(f"{path}: no such checkpoint file (for stage {stage!r})")
        data = path.read_bytes()  # read once: loaded, and fingerprinted below
        try:
            raw = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
            policy = policy_from_checkpoint(raw, str(path))
        except Exception as e:  # torch raises many kinds on a file that is not a checkpoint
            raise CheckpointError(f"{path}: not a RiEMann training checkpoint ({e})") from e
        demos = raw.get("demos") or {}
        if demos and (demos.get("task"), demos.get("stage")) != (task, stage):
            raise CheckpointError(
                f"{path}: trained on {demos.get('task')}/{demos.get('stage')} demonstrations, "
                f"not {task}/{stage}"
            )
        if (stage in direction_stages) != policy.config.direction:
            need = "predicts a direction" if stage in direction_stages else "predicts no direction"
            raise CheckpointError(
                f"{path}: stage {stage!r} of {task} needs a policy that {need} "
                f"(the checkpoint's config has direction: {policy.config.direction})"
            )
        digest = hashlib.sha256(data).hexdigest()[:16]
        out[stage] = StageNetwork(policy, path, digest, demos)
    return out


def stage_settings(
    network: ScenePolicy,
    stage: str,
    turns: int | None = None,
    refine: Collection[str] | None = None,
    in_hand: bool | None = None,
    modes: int | None = None,
) -> PredictionSettings:
    """The settings of a stage's first prediction: its checkpoint's
    (:attr:`ScenePolicy.settings`), overridden by those given: ``turns``, the stages to
    ``refine`` (the others are not), ``in_hand``, ``modes``."""
    refined = None if refine is None else stage in refine
    return network.settings.override(turns=turns, refine=refined, in_hand=in_hand, modes=modes)


def corrects_hold(network: ScenePolicy, settings: PredictionSettings) -> bool:
    """Whether a stage's first prediction is moved by how the object sits in the hand
    (:func:`~riemann.policy.registration.in_hand`), as :meth:`ScenePolicy.predict` does
    given the hand: a refined stage, with ``in_hand``, whose network learnt how its
    demonstrations held the object (its held template)."""
    return settings.refine and settings.in_hand and network.held_template is not None


class NetworkPolicy:
    """Trained networks in the stages they were given for, ``fallback`` in the others.

    A network that predicts a direction acts in closed loop: its direction is re-predicted
    from every fresh observation. A stage's first prediction is made as its checkpoint
    records (:func:`stage_settings`; ``turns``, ``refine`` and ``in_hand`` given override
    it): averaged over turns of the scene (:meth:`ScenePolicy.predict`), refined by the
    network's registration template (:mod:`riemann.policy.registration`), and in a stage
    that starts with the object in the hand, moved by how it sits there against the
    demonstrations' hold (:func:`corrects_hold`). The closed loop's re-predictions take the
    scene as observed, so that the loop keeps the camera's pace, and read only the
    direction. ``predict_s`` collects the time of every prediction, per stage: the
    policy's alone, the observation's rendering (``Observation.seconds``) excluded.
    """

    def __init__(
        self,
        networks: dict[str, ScenePolicy],
        fallback: Policy | None = None,
        turns: int | None = None,
        refine: Collection[str] | None = None,
        in_hand: bool | None = None,
        modes: int | None = None,
    ):
        self.networks, self.fallback = networks, fallback
        self.settings = {
            stage: stage_settings(net, stage, turns, refine, in_hand, modes)
            for stage, net in networks.items()
        }
        self.predict_s: dict[str, list[float]] = {stage: [] for stage in networks}

    def _predict(self, stage: str, xyz: np.ndarray, rgb: np.ndarray) -> dict:
        t0 = time.perf_counter()
        out = self.networks[stage].predict(xyz, rgb, turns=1, refine=False)
        self.predict_s[stage].append(time.perf_counter() - t0)
        return out

    def act(self, stage: str, observation: Observation) -> Action:
        if stage not in self.networks:
            if self.fallback is None:
                raise ValueError(f"no network for stage {stage!r} and no fallback policy")
            return self.fallback.act(stage, observation)
        network, settings = self.networks[stage], self.settings[stage]
        xyz, rgb = observation.xyz, observation.rgb  # rendered here, outside the clock
        hand = {}
        if corrects_hold(network, settings):
            hand = {"tcp_pose": observation.tcp_pose, "hand_mask": observation.hand_mask}
        t0 = time.perf_counter()
        out = network.predict(
            xyz, rgb, settings.turns, settings.refine, modes=settings.modes, **hand
        )
        self.predict_s[stage].append(time.perf_counter() - t0)
        if out["direction"] is None:
            return Action(out["pose"])

        def read(xyz: np.ndarray, rgb: np.ndarray) -> np.ndarray:
            return self._predict(stage, xyz, rgb)["direction"]

        return Action(out["pose"], ClosedLoopDirection(read, out["direction"]))


def check_test_seeds(seeds: Iterable[int], networks: dict[str, StageNetwork]) -> None:
    """Refuse test seeds a policy could have seen: below :data:`TEST_SEED_START` (the
    demonstration range) or among the seeds its checkpoint recorded as demonstrations."""
    seeds = list(seeds)
    low = [s for s in seeds if s < TEST_SEED_START]
    if low:
        raise ValueError(
            f"test seeds must be at least {TEST_SEED_START}: seeds {DEMO_SEEDS.start}.."
            f"{DEMO_SEEDS.stop - 1} are demonstration seeds, and a policy must be tested on "
            f"scenes it never saw (got {low[0]})"
        )
    for stage, net in networks.items():
        seen = set(net.demos.get("seeds", ())) & set(seeds)
        if seen:
            raise ValueError(
                f"{net.path}: the {stage} policy was trained on the scenes of seeds "
                f"{sorted(seen)[:5]}, which are among the test seeds; choose other ones"
            )


def parse_checkpoints(items: list[str]) -> dict[str, str]:
    """``["pick=a.ckpt", "place=b.ckpt"]`` -> ``{"pick": "a.ckpt", "place": "b.ckpt"}``."""
    out = {}
    for item in items:
        stage, sep, path = item.partition("=")
        if not sep or not stage or not path:
            raise ValueError(f"--checkpoints takes STAGE=CKPT items, got {item!r}")
        if stage in out:
            raise ValueError(f"--checkpoints names stage {stage!r} twice")
        out[stage] = path
    return out
