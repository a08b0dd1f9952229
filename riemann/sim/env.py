"""The environment: one episode of one task in one setting, built from a seed.

``make(task, setting, seed)`` samples the layout, builds the SAPIEN scene (ring table,
Panda, objects, floating hand, six cameras), lets dropped objects settle, and re-draws the
layout (``attempt`` 1, 2, ...) while the expert's first action would be infeasible, as the
paper excludes cases without a collision-free motion (appendix A.5). Stages run in order
and the scene carries its state from one stage to the next.
"""

from __future__ import annotations

import numpy as np

from riemann.geometry import rigid_transform_error
from riemann.sim.builder import build_actor, create_scene
from riemann.sim.cameras import TABLE_SHARE, CameraRig
from riemann.sim.robot import FloatingGripper, load_panda_arm
from riemann.sim.settings import STAGES, check_task_setting, sample_layout
from riemann.sim.table import table_parts
from riemann.sim.tasks import TASK_CLASSES, Direction, Task, all_instances, instance_names

MAX_ATTEMPTS = 25


class InfeasibleLayout(RuntimeError):
    """No layout of a seed that the expert can solve (:data:`MAX_ATTEMPTS` tried)."""


class Env:
    """One episode. Use :func:`make`; see the module docstring."""

    def __init__(
        self,
        task: str,
        setting: str,
        seed: int,
        n_points: int = 8192,
        user_mesh: str | None = None,
        instance: str | None = None,
        table_share: float | None = TABLE_SHARE,
    ) -> None:
        check_task_setting(task, setting)
        self.table_share = table_share
        if instance is not None and instance not in all_instances(task):
            raise ValueError(
                f"{task}: unknown instance {instance!r}; expected one of "
                f"{', '.join(all_instances(task))}"
            )
        self.task_name, self.setting, self.seed = task, setting, int(seed)
        self.stages: tuple[str, ...] = STAGES[task]
        self.n_points = n_points
        self._done: list[str] = []
        reasons = []
        for attempt in range(MAX_ATTEMPTS):
            layout = sample_layout(task, setting, seed, instance_names(task), attempt)
            if instance is not None:
                layout.instance = instance
            self._build(layout, user_mesh)
            why = self.task.resting() or self.task.feasible()
            if why is None:
                self.attempt = attempt
                return
            reasons.append(why)
        raise InfeasibleLayout(
            f"{task}/{setting} seed {seed}: no feasible layout in "
            f"{MAX_ATTEMPTS} attempts (last: {reasons[-1]})"
        )

    def _build(self, layout, user_mesh) -> None:
        self.scene = create_scene()
        self.table = build_actor(self.scene, table_parts(), "table", np.eye(4), "static")
        self.arm = load_panda_arm(self.scene)
        self.gripper = FloatingGripper(self.scene)
        self.task: Task = TASK_CLASSES[layout.task](self.scene, layout, self.gripper, user_mesh)
        dropped = layout.target.rotation is not None or bool(layout.distractors)
        self.task.settle(360 if dropped else 60)
        self.rig = CameraRig(self.scene, self.n_points, self.table_share, robot=self.arm)
        self.layout = layout

    # -- the API -----------------------------------------------------------------------
    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        """The fused scene cloud: ``xyz`` and ``rgb``, float32 (N, 3), world frame."""
        cloud = self.rig.observe()
        return cloud.xyz, cloud.rgb

    def observe_labelled(self):
        """The cloud with per-point actor ids (:class:`riemann.sim.cameras.Cloud`)."""
        return self.rig.observe()

    @property
    def target_id(self) -> int:
        """Renderer id of the target object (the faucet: base and handle ids)."""
        return self.task.target_entity.per_scene_id

    def target_ids(self) -> set[int]:
        """All renderer ids that belong to the target object."""
        return self.task.target_ids()

    def hand_ids(self) -> set[int]:
        """Renderer ids of the hand's links (a robot tells its own points from the scene's)."""
        return {link.entity.per_scene_id for link in self.gripper.art.get_links()}

    def tcp_pose(self) -> np.ndarray:
        """The hand's TCP pose now, (4, 4) world: the robot's own state."""
        return self.gripper.tcp_pose()

    @property
    def holds(self) -> dict[str, str]:
        """``{stage: earlier stage}``: the stages that start with the object the earlier
        one grasped in the hand (a pick-and-place task's place)."""
        return self.task.holds

    @property
    def direction_stages(self) -> tuple[str, ...]:
        """The stages that move along a closed-loop direction (Turn Faucet's ``turn``)."""
        return self.task.direction_stages

    def _check_stage(self, stage: str) -> None:
        if stage not in self.stages:
            raise ValueError(
                f"{self.task_name}: unknown stage {stage!r}; expected one of "
                f"{', '.join(self.stages)}"
            )

    def expert(self, stage: str) -> dict:
        """The expert's target for ``stage``: ``{"pose": (4, 4), "direction": (3,) | None,
        "equivalent": [(4, 4), ...]}``, ``equivalent`` every pose that does the stage as
        well as ``pose`` (the push poses beside a cross handle's four spokes; ``[pose]``
        alone elsewhere), so that a policy's error is taken to the nearest of them."""
        self._check_stage(stage)
        out = self.task.expert(stage)
        pose = np.asarray(out["pose"], dtype=np.float64)
        equivalent = [np.asarray(q, dtype=np.float64) for q in out.get("equivalent", [pose])]
        return {"pose": pose, "direction": out["direction"], "equivalent": equivalent}

    def expert_direction(self) -> np.ndarray:
        """The expert's direction now, read from the simulator (a ``direction_stages``
        stage only); :class:`riemann.sim.runner.Expert` calls it at every control step."""
        if not self.direction_stages:
            raise ValueError(f"{self.task_name} has no direction; only turn_faucet does")
        return self.task.expert_direction()

    def execute(self, stage: str, pose: np.ndarray, direction: Direction | None = None) -> dict:
        """Execute ``pose`` (and ``direction``) for ``stage`` in physics.

        Returns ``{"success": bool, "reason": str}``. For a stage in
        ``direction_stages`` (``turn``), ``direction`` is a (3,) vector or a callable
        ``(xyz, rgb) -> (3,)``, called at every control step (1.5 cm of motion) with a fresh
        observation, or with ``(None, None)`` when it has ``uses_observation = False``
        (the expert reads the simulator instead); the hand starts where ``grasp`` left it,
        so the turn's ``pose`` is only checked to be rigid (the expert gives the current
        one).
        """
        self._check_stage(stage)
        pose = np.asarray(pose, dtype=np.float64)
        why = rigid_transform_error(pose)
        if why is not None:
            raise ValueError(f"{self.task_name} {stage}: pose must be a rigid 4x4 transform: {why}")
        expected = self.stages[len(self._done)] if len(self._done) < len(self.stages) else None
        if stage != expected:
            raise ValueError(
                f"{self.task_name}: stages run in order {self.stages}; expected "
                f"{expected!r}, got {stage!r}"
            )
        self._done.append(stage)
        observe = None
        if callable(direction) and getattr(direction, "uses_observation", True):
            observe = self.observe
        return self.task.execute(stage, pose, direction, observe)

    def meta(self, stage: str) -> dict:
        """Demonstration metadata of ``stage``: task and its version, setting, seed,
        instances and poses, and the earlier stage whose object it starts holding."""
        held = {"holds": self.holds[stage]} if stage in self.holds else {}
        return {
            "task": self.task_name,
            "task_version": self.task.version,
            "stage": stage,
            **held,
            "setting": self.setting,
            "seed": self.seed,
            "attempt": self.attempt,
            **self.task.meta(),
        }


def make(task: str, setting: str, seed: int, **options) -> Env:
    """Build the episode ``seed`` of ``task`` in ``setting``: :class:`Env` with its options.

    ``n_points`` (8192): points per observation. ``user_mesh``: a mesh file to use as the
    target object (Mug on Rack, Plane on Shelf), in the canonical frame of that object (see
    :mod:`riemann.assets`). ``instance``: force a named instance instead of the setting's
    draw, e.g. a paper Table 6 mug (``"flat"``, ``"tall"``, ``"fat"``, ``"new"``) in setting
    NP. ``table_share``: the share of the points given to the table (by its geometry); the
    robot arm gets ``ROBOT_SHARE`` and the receivers and objects the rest (see
    :func:`riemann.sim.cameras.downsample`); None samples the whole cloud by one
    farthest-point sampling.
    """
    return Env(task, setting, seed, **options)
