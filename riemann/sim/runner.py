"""The one episode loop: any policy, stage by stage, in physics.

A policy is anything with ``act(stage, observation) -> Action`` (:class:`Policy`). The
runner gives it the scene as the cameras see it at the start of the stage
(:class:`Observation`, rendered only when something reads it), executes its action and
scores the action against the expert's target for the state the policy saw, so demos, the
oracle table and the evaluation of a trained network are the same loop with different
policies:

* :class:`Expert`: the scripted expert (it reads the simulator, not the cloud);
* :class:`PerturbedExpert`: the expert with one stage's pose moved or turned;
* a trained network per stage: :class:`riemann.evaluation.networks.NetworkPolicy` (the
  simulator never imports the policy; :mod:`riemann.evaluation.networks` joins them).

For a task's ``direction_stages`` (Turn Faucet's ``turn``) an action's direction is a
:class:`ClosedLoopDirection`: the environment calls it with a fresh observation at every
control step (the paper's closed loop), or with ``(None, None)`` when it does not use one.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from riemann.geometry import geodesic_distance, rotation_angle
from riemann.sim.cameras import Cloud
from riemann.sim.env import Env
from riemann.sim.tasks import Direction


class Observation:
    """The scene at the start of a stage; rendered on first access and kept."""

    def __init__(self, env: Env) -> None:
        self._env = env
        self._cloud: Cloud | None = None
        self.seconds: float | None = None  # render + fuse + sample time, once rendered

    def _get(self) -> Cloud:
        if self._cloud is None:
            t0 = time.perf_counter()
            self._cloud = self._env.observe_labelled()
            self.seconds = time.perf_counter() - t0
        return self._cloud

    @property
    def xyz(self) -> np.ndarray:
        """(N, 3) float32, world frame."""
        return self._get().xyz

    @property
    def rgb(self) -> np.ndarray:
        """(N, 3) float32 in [0, 1]."""
        return self._get().rgb

    @property
    def hand_mask(self) -> np.ndarray:
        """(N,) bool: the points on the hand (the robot knows its own links)."""
        return np.isin(self._get().ids, list(self._env.hand_ids()))

    @property
    def tcp_pose(self) -> np.ndarray:
        """(4, 4): the hand's TCP pose when the stage starts (the robot's own state)."""
        return self._env.tcp_pose()

    @property
    def target_mask(self) -> np.ndarray:
        """(N,) bool: the points on the target object (the renderer's segmentation)."""
        return np.isin(self._get().ids, list(self._env.target_ids()))


@dataclass
class Action:
    """A stage's command: the target end-effector pose (4, 4) and, for a direction stage,
    a (3,) direction or a closed-loop callable ``(xyz, rgb) -> (3,)``."""

    pose: np.ndarray
    direction: Direction | None = None


class Policy(Protocol):
    """Maps a stage's observation to an action."""

    def act(self, stage: str, observation: Observation) -> Action: ...


@dataclass
class ClosedLoopDirection:
    """A direction re-read at every control step: ``read(xyz, rgb) -> (3,)``.

    ``first``: the direction on the stage's own observation, the one scored against the
    expert's; ``uses_observation`` False makes the environment skip rendering (the
    expert reads the simulator).
    """

    read: Callable[[np.ndarray | None, np.ndarray | None], np.ndarray]
    first: np.ndarray
    uses_observation: bool = True

    def __call__(self, xyz: np.ndarray | None, rgb: np.ndarray | None) -> np.ndarray:
        return self.read(xyz, rgb)


class Expert:
    """The scripted expert of one episode: ground-truth targets, closed-loop direction."""

    def __init__(self, env: Env) -> None:
        self.env = env

    def act(self, stage: str, observation: Observation) -> Action:
        target = self.env.expert(stage)
        if stage in self.env.direction_stages:
            read = lambda xyz, rgb: self.env.expert_direction()  # noqa: E731
            return Action(target["pose"], ClosedLoopDirection(read, target["direction"], False))
        return Action(target["pose"], target["direction"])


PERTURBATIONS = {"3cm": (0.03, 0.0), "30deg": (0.0, np.deg2rad(30.0))}


def perturb(
    pose: np.ndarray, rng: np.random.Generator, distance: float = 0.0, angle: float = 0.0
) -> np.ndarray:
    """``pose`` moved ``distance`` m in a random direction and turned ``angle`` rad about a
    random axis through its origin (for checking that the success test can fail)."""
    out = pose.copy()
    if distance:
        d = rng.normal(size=3)
        out[:3, 3] += distance * d / np.linalg.norm(d)
    if angle:
        axis = rng.normal(size=3)
        out[:3, :3] = (
            Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).as_matrix() @ pose[:3, :3]
        )
    return out


class PerturbedExpert:
    """The expert with the pose of ``stage`` (or of every stage: ``"all"``) perturbed by
    ``kind`` (a key of :data:`PERTURBATIONS`). A pose is moved or turned once; a closed-loop
    direction is turned by one fixed rotation at every control step (a shift does not
    apply to a direction)."""

    def __init__(self, env: Env, stage: str, kind: str, rng: np.random.Generator) -> None:
        self.expert, self.stage, self.rng = Expert(env), stage, rng
        self.distance, self.angle = PERTURBATIONS[kind]

    def act(self, stage: str, observation: Observation) -> Action:
        action = self.expert.act(stage, observation)
        if self.stage not in (stage, "all"):
            return action
        pose = perturb(action.pose, self.rng, self.distance, self.angle)
        d = action.direction
        if isinstance(d, ClosedLoopDirection) and self.angle:
            turn = perturb(np.eye(4), self.rng, 0.0, self.angle)[:3, :3]
            d = ClosedLoopDirection(
                lambda xyz, rgb: turn @ action.direction(xyz, rgb),
                turn @ d.first,
                d.uses_observation,
            )
        return Action(pose, d)


@dataclass
class StageResult:
    """One stage of an episode: the outcome in physics and the action's error against the
    expert's target for the same state (radians and metres; degrees for the direction)."""

    stage: str
    success: bool
    reason: str
    geodesic: float
    translation_error: float
    rotation_error_deg: float
    direction_error_deg: float | None = None
    act_s: float = 0.0  # the policy's time to act (predict, for a network)
    observe_s: float | None = None  # rendering the stage's observation, when it was read

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class EpisodeResult:
    """Success of the whole episode (every stage) and each stage's :class:`StageResult`."""

    success: bool
    reason: str
    stages: list[StageResult] = field(default_factory=list)
    execute_s: float = 0.0

    def to_dict(self) -> dict:
        return {
            "success": self.success,
            "reason": self.reason,
            "execute_s": self.execute_s,
            "stages": [s.to_dict() for s in self.stages],
        }


Recorder = Callable[[str, Observation, dict, Action], None]


def run_episode(env: Env, policy: Policy, record: Recorder | None = None) -> EpisodeResult:
    """Run every stage of ``env`` with ``policy`` until one fails.

    ``record(stage, observation, expert_target, action)``, when given, is called once each
    stage's action is chosen, before it is executed (``riemann.demos`` writes the
    demonstration file there, the evaluation draws its figure).
    """
    t_start = time.perf_counter()
    episode = EpisodeResult(success=True, reason="")
    for stage in env.stages:
        observation = Observation(env)
        expert = env.expert(stage)
        t0 = time.perf_counter()
        action = policy.act(stage, observation)
        act_s = time.perf_counter() - t0
        if record is not None:
            record(stage, observation, expert, action)
        errors = _errors(expert, action, env, stage)
        outcome = env.execute(stage, action.pose, action.direction)
        episode.stages.append(
            StageResult(
                stage,
                outcome["success"],
                outcome["reason"],
                **errors,
                act_s=act_s,
                observe_s=observation.seconds,
            )
        )
        if not outcome["success"]:
            episode.success, episode.reason = False, f"{stage}: {outcome['reason']}"
            break
    episode.execute_s = time.perf_counter() - t_start
    return episode


def _errors(expert: dict, action: Action, env: Env, stage: str) -> dict:
    """The action's errors against the expert's target (before either moves anything), or
    against the nearest of the poses that do the stage as well (a cross handle's spokes)."""
    pose = np.asarray(action.pose, dtype=np.float64)
    geodesics = [float(geodesic_distance(q, pose)) for q in expert["equivalent"]]
    target = expert["equivalent"][int(np.argmin(geodesics))]
    out = {
        "geodesic": min(geodesics),
        "translation_error": float(np.linalg.norm(pose[:3, 3] - target[:3, 3])),
        "rotation_error_deg": float(
            np.degrees(
                rotation_angle(torch.as_tensor(target[:3, :3]), torch.as_tensor(pose[:3, :3]))
            )
        ),
    }
    d = action.direction
    if stage in env.direction_stages and d is not None:
        d = np.asarray(d.first if isinstance(d, ClosedLoopDirection) else d, dtype=np.float64)
        e = np.asarray(expert["direction"], dtype=np.float64)
        # atan2 of the cross and dot products: exact near 0, where arccos loses digits.
        angle = np.arctan2(np.linalg.norm(np.cross(d, e)), d @ e)
        out["direction_error_deg"] = float(np.degrees(angle))
    return out
