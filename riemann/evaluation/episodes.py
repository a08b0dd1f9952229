"""The episodes of one physics evaluation, and their resumable log.

Each episode's record is appended to ``episodes.jsonl`` as it finishes, under the
evaluation's fingerprint (:func:`evaluation_fingerprint`: the task's version, the
checkpoints' bytes, the scene options, the prediction settings), so that a rerun of the
same evaluation resumes where it stopped and a changed one runs afresh. A seed whose
scene has no feasible layout is recorded as such and replaced by the next one past the
range (:func:`episode_seeds`), so that every setting's row has the same episode count.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from riemann.evaluation.networks import NetworkPolicy, StageNetwork
from riemann.files import write_text
from riemann.policy import ScenePolicy
from riemann.policy.registration import VERSION as REGISTRATION_VERSION
from riemann.sim import InfeasibleLayout, make
from riemann.sim.runner import Action, Expert, Observation, run_episode
from riemann.sim.tasks import TASK_CLASSES


def evaluation_fingerprint(
    task: str,
    networks: dict[str, StageNetwork],
    n_points: int,
    env_options: dict,
    turns: dict[str, int],
    refined: list[str],
    modes: dict[str, int] | None = None,
) -> str:
    # The task's version too: a changed benchmark (its success rule, its expert) reruns.
    parts = [f"{task}@{TASK_CLASSES[task].version}", str(n_points)]
    parts += [f"{s}={n.fingerprint}" for s, n in sorted(networks.items())]
    if env_options:  # absent for the plain evaluation, so its old logs still resume
        parts.append(json.dumps(env_options, sort_keys=True))
    if len(set(turns.values())) > 1:
        parts.append("turns=" + ",".join(f"{s}:{k}" for s, k in sorted(turns.items())))
    elif set(turns.values()) - {1}:  # likewise
        parts.append(f"turns={next(iter(turns.values()))}")
    if refined:  # likewise (old checkpoints have no registration template)
        parts.append(f"refine@{REGISTRATION_VERSION}={','.join(refined)}")
    if modes:  # likewise
        parts.append("modes=" + ",".join(f"{s}:{k}" for s, k in sorted(modes.items())))
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]


def load_done(path: Path, fingerprint: str) -> tuple[dict[tuple[str, int], dict], int]:
    """Finished episodes of the same evaluation (same checkpoints), keyed by (setting, seed),
    and the number of lines the log holds."""
    done, lines = {}, []
    if path.exists():
        lines = path.read_text().splitlines()
        for line in lines:
            try:
                ep = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut by a kill: that episode runs again
            if ep.get("fingerprint") == fingerprint:
                done[(ep["setting"], ep["seed"])] = ep
    return done, len(lines)


def prune_log(path: Path, done: dict[tuple[str, int], dict], n_lines: int) -> None:
    """Rewrite the log of ``n_lines`` with ``done``'s episodes alone (dropping other
    checkpoints' and lines cut by a kill), so that it holds one evaluation instead of
    growing by one every time the checkpoints change, and a cut line cannot swallow the
    next episode appended."""
    if n_lines > len(done):
        write_text(path, "".join(json.dumps(ep) + "\n" for ep in done.values()))


@dataclass
class EpisodeRunner:
    """Runs one evaluation's episodes and logs each record (a rerun skips them); a seed
    with no feasible layout gets a record saying so. The first seed's is drawn."""

    task: str
    policies: dict[str, ScenePolicy]
    options: dict  # NetworkPolicy's turns, refine, in_hand, modes
    env_options: dict  # make's
    fingerprint: str
    log: Path | None
    figures: Path | None
    first_seed: int

    def __call__(self, setting: str, seed: int) -> dict:
        t0 = time.perf_counter()
        record = {"fingerprint": self.fingerprint, "setting": setting, "seed": seed}
        try:
            env = make(self.task, setting, seed, **self.env_options)
        except InfeasibleLayout as e:
            record["infeasible"] = str(e)
        else:
            policy = NetworkPolicy(self.policies, Expert(env), **self.options)
            figure = None
            if self.figures is not None and seed == self.first_seed:
                figure = self.figures / f"{self.task}_{setting}.png"
            recorder = _figure_recorder(self.policies, figure, self.task, setting, seed)
            result = run_episode(env, policy, recorder)
            record.update(predict_s=policy.predict_s, **result.to_dict())
            record["wall_s"] = time.perf_counter() - t0  # building the scene included
        if self.log is not None:
            self.log.parent.mkdir(parents=True, exist_ok=True)
            with self.log.open("a") as f:
                f.write(json.dumps(record) + "\n")
        return record


def episode_seeds(
    setting: str, seeds: range, records: dict[tuple[str, int], dict], run
) -> Iterator[int]:
    """The seeds whose episodes make ``setting``'s row, as they are found: those of
    ``seeds``, a seed with no feasible layout (:class:`~riemann.sim.InfeasibleLayout`)
    replaced by the next one past the range that has one, so that every row has
    ``len(seeds)`` episodes and a rerun picks the same ones. ``run(setting, seed)`` runs
    (and logs) an episode that ``records`` lacks."""
    found = 0
    spare = range(seeds.stop, seeds.stop + len(seeds))  # at most one spare per seed
    for k in (*seeds, *spare):
        if found == len(seeds):
            return
        if (setting, k) not in records:
            records[(setting, k)] = run(setting, k)
        if "infeasible" not in records[(setting, k)]:
            found += 1
            yield k
    raise RuntimeError(
        f"{setting}: only {found} of the {2 * len(seeds)} seeds from {seeds.start} have a "
        f"feasible layout; the last: {records[(setting, spare[-1])]['infeasible']}"
    )


def _figure_recorder(policies: dict[str, ScenePolicy], path: Path | None, task, setting, seed):
    """A runner recorder that draws the first network stage of the episode to ``path``."""
    if path is None:
        return None
    drawn = []

    def record(stage: str, observation: Observation, target: dict, action: Action) -> None:
        if stage in policies and not drawn:
            from riemann.evaluation.plots import plot_stage

            title = f"{task} / {setting} (seed {seed}), {stage}"
            xyz, rgb = observation.xyz, observation.rgb
            plot_stage(policies[stage], xyz, rgb, target["pose"], action.pose, title, path)
            drawn.append(stage)

    return record
