"""The scripted expert's episodes written as demonstration files.

For every episode seed the expert runs the episode (:func:`riemann.sim.runner.run_episode`);
before each stage is executed, the scene and the expert's target are written as
``<out>/<task>/<stage>/<setting>/episode_XXXXXX.npz`` (:mod:`riemann.data.demo`), so the
next stage sees the state the expert left. An episode whose expert action fails in physics
keeps the stages written before the failure and is reported. With ``skip_existing``, an
episode whose files all exist, made by the task's current version
(:attr:`riemann.sim.tasks.base.Task.version`), is skipped, so an interrupted run resumes
and a cache made before a change to the task is made again. Demonstration seeds are 0 to
99 999; 100 000 and above are the test seeds of evaluation (see :mod:`riemann.sim`), and
are refused here, so that no policy is tested on a scene it saw.
"""

from __future__ import annotations

from pathlib import Path

from tqdm import tqdm

from riemann.data.demo import (
    Demo,
    DemoFormatError,
    demo_dir,
    demo_filename,
    read_demo,
    write_demo,
)
from riemann.sim import DEMO_SEEDS, STAGES, make
from riemann.sim.runner import Expert, Observation, run_episode
from riemann.sim.tasks import TASK_CLASSES


def check_demo_seeds(first: int, episodes: int) -> None:
    """Refuse demonstration seeds outside :data:`~riemann.sim.DEMO_SEEDS`: the seeds from
    100 000 on are evaluation's, and a policy must never be tested on a scene it saw."""
    last = first + episodes - 1
    if first < DEMO_SEEDS.start or last >= DEMO_SEEDS.stop:
        raise ValueError(
            f"demonstration seeds must lie in {DEMO_SEEDS.start}..{DEMO_SEEDS.stop - 1} "
            f"(seeds from {DEMO_SEEDS.stop} on are the test seeds of evaluation), "
            f"got {first}..{last}"
        )


def is_current(path: Path, task: str) -> bool:
    """Whether ``path`` is a readable demonstration made by ``task``'s current version
    (files from before versions were recorded are version 1)."""
    if not path.exists():
        return False
    try:
        return read_demo(path).meta.get("task_version", 1) == TASK_CLASSES[task].version
    except DemoFormatError:  # truncated by an interrupted run: made again
        return False


def generate(
    task: str,
    setting: str,
    episodes: int,
    seed: int,
    out: Path,
    n_points: int = 8192,
    mesh: str | None = None,
    instance: str | None = None,
    skip_existing: bool = False,
) -> tuple[int, list[str]]:
    """Write the demonstrations; returns (files written, failure messages)."""
    check_demo_seeds(seed, episodes)
    written, failures = 0, []
    for s in tqdm(range(seed, seed + episodes), desc=f"{task}/{setting}", unit="episode"):
        paths = {st: demo_dir(out, task, st, setting) / demo_filename(s) for st in STAGES[task]}
        if skip_existing and all(is_current(p, task) for p in paths.values()):
            continue
        env = make(task, setting, s, n_points=n_points, user_mesh=mesh, instance=instance)

        def record(
            stage: str, observation: Observation, target: dict, _action, env=env, paths=paths
        ):
            demo = Demo(
                observation.xyz,
                observation.rgb,
                target["pose"],
                target["direction"],
                env.meta(stage),
                observation.target_mask,
                observation.hand_mask,
                observation.tcp_pose,
            )
            write_demo(paths[stage], demo)

        episode = run_episode(env, Expert(env), record)
        written += len(episode.stages)
        if not episode.success:
            failures.append(f"seed {s} {episode.reason}")
    return written, failures
