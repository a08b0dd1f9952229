"""Tasks, the five test settings of paper section 5.1, seed ranges, and the layout sampler.

Settings:

* ``T``: training distribution. The target object stands in its task's fixed quarter and
  the receiver in the other quarter, each rotated about z only, within a 90 degree range
  (nominal yaw +- 45 degrees); training instances.
* ``NI``: as T with a held-out instance of the target object's category.
* ``NP``: the target object and the receiver anywhere on the table (any region, any
  yaw); the target object under an arbitrary 3D rotation, then dropped and left to settle
  so that it rests stably (the faucet, fixed to the table, turns about z only and its
  handle starts at a random angle).
* ``DO``: as T with 3 to 5 distracting objects on the table.
* ``ALL``: NI + NP + DO.

Seeds: episode seeds 0 to 99 999 are for demonstrations, seeds from 100 000 on are for
tests and evaluation (the oracle table uses 100 000 to 100 019). Nothing refuses a seed
outside its range; keeping the two apart is the caller's job.

The sampler is pure numpy, so pose distributions are testable without physics or
rendering. A layout depends only on (task, setting, seed, attempt); ``attempt`` lets the
environment re-draw a layout whose expert action turns out infeasible after settling.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from riemann.assets import DISTRACTOR_KINDS
from riemann.sim.table import INNER_RADIUS, OUTER_RADIUS, REGIONS, Region, sample_in_region

TASKS: tuple[str, ...] = ("mug_on_rack", "plane_on_shelf", "turn_faucet")
SETTINGS: tuple[str, ...] = ("T", "NI", "NP", "DO", "ALL")
STAGES: dict[str, tuple[str, ...]] = {
    "mug_on_rack": ("pick", "place"),
    "plane_on_shelf": ("pick", "place"),
    "turn_faucet": ("grasp", "turn"),
}
DEMO_SEEDS = range(0, 100_000)
TEST_SEED_START = 100_000
YAW_RANGE = np.pi / 2  # T: rotations about z within 90 degrees


@dataclass(frozen=True)
class SettingSpec:
    """What a setting changes relative to T."""

    new_instance: bool
    new_pose: bool
    distractors: bool


SETTING_SPECS: dict[str, SettingSpec] = {
    "T": SettingSpec(False, False, False),
    "NI": SettingSpec(True, False, False),
    "NP": SettingSpec(False, True, False),
    "DO": SettingSpec(False, False, True),
    "ALL": SettingSpec(True, True, True),
}


@dataclass(frozen=True)
class TaskLayoutSpec:
    """Where a task's objects go in T and how much room they need (footprint radii)."""

    target_region: str
    receiver_region: str | None
    target_radius: float
    receiver_radius: float
    target_yaw: float  # nominal yaw in the world, relative to the direction to the centre
    receiver_yaw: float


LAYOUT_SPECS: dict[str, TaskLayoutSpec] = {
    "mug_on_rack": TaskLayoutSpec("quarter_left", "quarter_right", 0.1, 0.13, 0.0, np.pi),
    "plane_on_shelf": TaskLayoutSpec(
        "quarter_left", "quarter_right", 0.12, 0.22, np.pi / 2, np.pi / 2
    ),
    "turn_faucet": TaskLayoutSpec("quarter_left", None, 0.12, 0.0, np.pi, 0.0),
}


@dataclass
class Placement:
    """Where one object goes: table point, yaw, region and (NP) a full initial rotation."""

    xy: np.ndarray
    yaw: float
    region: str
    rotation: np.ndarray | None = None  # (3, 3); None: upright, rotated by yaw about z

    def initial_rotation(self) -> np.ndarray:
        """The rotation the object is spawned with: (3, 3)."""
        if self.rotation is not None:
            return self.rotation
        return Rotation.from_euler("z", self.yaw).as_matrix()


@dataclass
class Layout:
    """One episode's sampled scene: instances and placements, before physics settles it."""

    task: str
    setting: str
    seed: int
    attempt: int
    instance: str
    target: Placement
    receiver: Placement | None
    distractors: list[tuple[str, int, Placement]] = field(default_factory=list)
    handle_angle: float = 0.0


def check_task_setting(task: str, setting: str) -> None:
    """Raise a ValueError naming the valid choices for an unknown task or setting."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {', '.join(TASKS)}")
    if setting not in SETTINGS:
        raise ValueError(f"unknown setting {setting!r}; expected one of {', '.join(SETTINGS)}")


def _centre_yaw(xy: np.ndarray) -> float:
    """Yaw of the direction from ``xy`` to the table centre."""
    return float(np.arctan2(-xy[1], -xy[0]))


def _random_regions(rng: np.random.Generator) -> list[Region]:
    """All regions, the first chosen with probability proportional to its area."""
    regions = list(REGIONS.values())
    spans = np.array([r.stop - r.start for r in regions])
    first = int(rng.choice(len(regions), p=spans / spans.sum()))
    return [regions[first]] + [r for i, r in enumerate(regions) if i != first]


def _place(
    rng: np.random.Generator,
    regions: list[Region],
    radius: float,
    nominal: float,
    free_yaw: bool,
    taken: list[tuple[np.ndarray, float]],
) -> Placement:
    """Rejection-sample a footprint of ``radius`` away from ``taken``, trying ``regions``
    in order."""
    r_min, r_max = INNER_RADIUS + 0.03 + radius, OUTER_RADIUS - 0.02 - radius
    if r_min > r_max:
        r_min = r_max = (r_min + r_max) / 2
    for region in regions:
        for _ in range(100):
            xy = sample_in_region(rng, region, margin=radius, r_min=r_min, r_max=r_max)
            if all(np.linalg.norm(xy - c) > radius + r + 0.06 for c, r in taken):
                if free_yaw:
                    yaw = float(rng.uniform(-np.pi, np.pi))
                else:
                    yaw = (
                        _centre_yaw(xy)
                        + nominal
                        + float(rng.uniform(-YAW_RANGE / 2, YAW_RANGE / 2))
                    )
                taken.append((xy, radius))
                return Placement(xy=xy, yaw=yaw, region=region.name)
    raise RuntimeError(f"no free spot of radius {radius} m in {[r.name for r in regions]}")


def sample_layout(
    task: str, setting: str, seed: int, instances: tuple[list[str], list[str]], attempt: int = 0
) -> Layout:
    """Draw one episode's layout.

    ``instances`` holds the (training, held-out) instance names of the task's target
    object; the receiver is the same in every setting, as in the paper.
    """
    check_task_setting(task, setting)
    spec, lay = SETTING_SPECS[setting], LAYOUT_SPECS[task]
    rng = np.random.default_rng([seed, attempt, TASKS.index(task), SETTINGS.index(setting)])
    names = instances[1] if spec.new_instance else instances[0]
    instance = names[int(rng.integers(len(names)))]
    taken: list[tuple[np.ndarray, float]] = []
    receiver = None
    if lay.receiver_region is not None:
        regions = _random_regions(rng) if spec.new_pose else [REGIONS[lay.receiver_region]]
        receiver = _place(rng, regions, lay.receiver_radius, lay.receiver_yaw, spec.new_pose, taken)
    regions = _random_regions(rng) if spec.new_pose else [REGIONS[lay.target_region]]
    target = _place(rng, regions, lay.target_radius, lay.target_yaw, spec.new_pose, taken)
    handle_angle = 0.0
    if spec.new_pose and task == "turn_faucet":
        handle_angle = float(rng.uniform(0.0, np.deg2rad(45.0)))
    elif spec.new_pose:
        target.rotation = Rotation.random(random_state=rng).as_matrix()
    distractors = []
    if spec.distractors:
        kinds = sorted(DISTRACTOR_KINDS)
        for _ in range(int(rng.integers(3, 6))):
            kind = kinds[int(rng.integers(len(kinds)))]
            try:
                place = _place(rng, _random_regions(rng), 0.07, 0.0, True, taken)
            except RuntimeError:
                continue  # the table is full: fewer distractors this episode
            distractors.append((kind, int(rng.integers(2**31)), place))
    return Layout(
        task, setting, seed, attempt, instance, target, receiver, distractors, handle_angle
    )
