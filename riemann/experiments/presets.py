"""The task presets ``conf/tasks/<task>.yaml`` and where each policy's results lie.

A preset names the recipes (``riemann.fit`` configs, applied in order) of each stage, for
RiEMann and for each baseline, the demonstrations they train on and the evaluation their
table rows come from (:class:`TaskPreset`). The reproduction (:mod:`riemann.reproduce`),
the tables and the sweeps read them, so an experiment is a YAML file, not a flag in code.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from riemann.policy.config import CONF_DIR, resolve_config_path
from riemann.policy.settings import PredictionSettings
from riemann.sim import SETTINGS, STAGES, TEST_SEED_START

RESULTS = Path("results")
POLICY = "riemann"  # the policy of the preset's ``stages``; ``baselines`` name the others
# A second row of RiEMann's: its shipped stages read once and unrefined, the paper's method
# as the paper describes it (the first row is the shipped configuration the presets say).
NETWORK_ALONE = "riemann-network"
NETWORK_ALONE_SETTINGS = PredictionSettings(turns=1, refine=False, in_hand=False, modes=1)
# The recipes of conf/recipe/ by the kind of stage a preset names, applied in order: the
# grasp of an object, and what a place onto a receiver or a turn changes in it.
RECIPE_KINDS = {"grasp": ("grasp",), "place": ("grasp", "place"), "turn": ("grasp", "turn")}


@dataclass(frozen=True)
class TaskPreset:
    """``conf/tasks/<task>.yaml``: the recipes (``riemann.fit`` configs, applied in order)
    of each stage for one policy, the demonstrations and the evaluation."""

    task: str
    recipes: dict[str, tuple[Path, ...]]
    demo_setting: str = "T"
    demo_episodes: int = 10
    settings: tuple[str, ...] = SETTINGS
    episodes: int = 20
    seed: int = TEST_SEED_START
    # How each stage's first prediction is made (PredictionSettings), written into its
    # shipped checkpoint; a baseline's is the paper's single reading, unrefined.
    turns: int = 1  # of the scene, averaged
    refine: tuple[str, ...] | None = None  # stages refined by registration; None: every one
    in_hand: bool = True  # a refined place moved by how the object sits in the hand
    modes: tuple[tuple[str, int], ...] = ()  # phi's modes read per stage; others 1

    policy: str = POLICY

    @classmethod
    def load(cls, task: str, policy: str = POLICY) -> TaskPreset:
        """The preset of ``task`` for ``policy``: RiEMann's ``stages`` or a baseline's."""
        path = CONF_DIR / "tasks" / f"{task}.yaml"
        data = yaml.safe_load(path.read_text())
        if data.get("task") != task:
            raise ValueError(f"{path}: task must be {task!r}, got {data.get('task')!r}")
        baselines = data.get("baselines") or {}
        if policy != POLICY and policy not in baselines:
            raise ValueError(
                f"{path}: no recipes for policy {policy!r}; it has {[POLICY, *baselines]}"
            )
        key = "stages" if policy == POLICY else f"baselines.{policy}"
        stages = (data.get("stages") if policy == POLICY else baselines[policy]) or {}
        if set(stages) != set(STAGES[task]):
            raise ValueError(f"{path}: {key} must be {list(STAGES[task])}, got {list(stages)}")
        demos, evaluation = data.get("demos", {}), data.get("evaluation", {})
        if policy != POLICY:
            evaluation = {**evaluation, "turns": 1, "refine": [], "modes": {}}
        modes = evaluation.get("modes") or {}
        if not isinstance(modes, dict) or not set(modes) <= set(STAGES[task]):
            raise ValueError(f"{path}: evaluation.modes must map stages of {task} to counts")
        return cls(
            task=task,
            recipes={s: _recipe_paths(stages[s]) for s in STAGES[task]},
            policy=policy,
            demo_setting=demos.get("setting", "T"),
            demo_episodes=int(demos.get("episodes", 10)),
            settings=tuple(evaluation.get("settings", SETTINGS)),
            episodes=int(evaluation.get("episodes", 20)),
            seed=int(evaluation.get("seed", TEST_SEED_START)),
            turns=int(evaluation.get("turns", 1)),
            refine=None if "refine" not in evaluation else tuple(evaluation["refine"] or ()),
            in_hand=bool(evaluation.get("in_hand", True)),
            modes=tuple(sorted((s, int(k)) for s, k in modes.items())),
        )

    def prediction(self, stage: str) -> PredictionSettings:
        """How ``stage``'s predictions are made in this preset's table row."""
        refine = self.refine is None or stage in self.refine
        return PredictionSettings(self.turns, refine, self.in_hand, dict(self.modes).get(stage, 1))

    def fit_args(self, stage: str, data: Path) -> list[str]:
        """The ``riemann.fit`` arguments that train ``stage`` on this preset's demos."""
        return [
            *(arg for recipe in self.recipes[stage] for arg in ("--config", str(recipe))),
            f"--data.root={data}",
            f"--data.task={self.task}",
            f"--data.stage={stage}",
            f"--data.setting={self.demo_setting}",
            f"--data.episodes={self.demo_episodes}",
            "--data.synthetic_episodes=0",
        ]


def _recipe_paths(entry: str | list[str]) -> tuple[Path, ...]:
    """A stage's kind of recipe (:data:`RECIPE_KINDS`), its recipe file, or its list of
    files applied in order, as resolved paths."""
    if isinstance(entry, str) and entry in RECIPE_KINDS:
        return tuple(CONF_DIR / "recipe" / f"{name}.yaml" for name in RECIPE_KINDS[entry])
    return tuple(resolve_config_path(p) for p in ([entry] if isinstance(entry, str) else entry))


def policy_results(results: Path, policy: str) -> Path:
    """Where a policy's checkpoints, evaluations and figures go: ``results/`` for RiEMann,
    ``results/network_alone/`` for its networks alone (no checkpoints of their own),
    ``results/baselines/<policy>/`` for a baseline."""
    if policy == POLICY:
        return results
    return results / "network_alone" if policy == NETWORK_ALONE else results / "baselines" / policy


def checkpoint_results(results: Path, policy: str) -> Path:
    """Where the checkpoints of a row's policy lie (the network-alone row's are RiEMann's)."""
    return policy_results(results, POLICY if policy == NETWORK_ALONE else policy)


def shipped_checkpoint(task: str, stage: str, results: Path = RESULTS) -> Path:
    return results / "checkpoints" / task / f"{stage}.ckpt"
