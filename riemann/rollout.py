"""Trained policies in the simulator: the join of :mod:`riemann.policy` and :mod:`riemann.sim`.

:class:`NetworkPolicy` puts one trained policy (:class:`riemann.policy.ScenePolicy`) per stage
behind the runner's policy protocol (the expert acts in stages without a checkpoint);
:func:`evaluate_in_physics` runs test episodes of every setting with it and aggregates
them the way paper Tables 1-3 report: success with a Wilson 95 % interval, per-stage
geodesic error against the expert's target for the state the policy saw, failure reasons,
predict time. Episodes are appended to ``episodes.jsonl`` as they finish, so a rerun of the
same evaluation resumes where it stopped.
"""

from __future__ import annotations

import hashlib
import io
import json
import time
from collections.abc import Collection, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from riemann.files import write_json, write_text
from riemann.metrics import count_failures, summary, wilson_interval
from riemann.policy import ScenePolicy, policy_from_checkpoint
from riemann.policy.registration import VERSION as REGISTRATION_VERSION
from riemann.policy.settings import PredictionSettings
from riemann.sim import (
    DEMO_SEEDS,
    SETTINGS,
    STAGES,
    TASKS,
    TEST_SEED_START,
    InfeasibleLayout,
    make,
)
from riemann.sim.runner import (
    Action,
    ClosedLoopDirection,
    Expert,
    Observation,
    Policy,
    run_episode,
)
from riemann.sim.tasks import TASK_CLASSES
from riemann.tables import markdown_table, write_csv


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


def _fingerprint(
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


def _load_done(path: Path, fingerprint: str) -> tuple[dict[tuple[str, int], dict], int]:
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


def _prune_log(path: Path, done: dict[tuple[str, int], dict], n_lines: int) -> None:
    """Rewrite the log of ``n_lines`` with ``done``'s episodes alone (dropping other
    checkpoints' and lines cut by a kill), so that it holds one evaluation instead of
    growing by one every time the checkpoints change, and a cut line cannot swallow the
    next episode appended."""
    if n_lines > len(done):
        write_text(path, "".join(json.dumps(ep) + "\n" for ep in done.values()))


def evaluate_in_physics(
    task: str,
    checkpoints: dict[str, str | Path],
    settings: Iterable[str] = SETTINGS,
    episodes: int = 20,
    seed: int = TEST_SEED_START,
    out: str | Path | None = None,
    n_points: int = 8192,
    figures: str | Path | None = None,
    env_options: dict | None = None,
    turns: int | None = None,
    refine: Collection[str] | None = None,
    in_hand: bool | None = None,
    modes: int | None = None,
) -> dict:
    """Run ``episodes`` test episodes (seeds ``seed ..``) of every setting with the networks
    acting in their stages and the expert in the others; returns the report.

    With ``out``, finished episodes go to ``out/episodes.jsonl`` (a rerun skips them) and
    the report to ``out/evaluation.{json,csv,md}``. With ``figures``, the first episode of
    each setting is drawn (``figures/<task>_<setting>.png``). ``env_options`` go to
    :func:`riemann.sim.make` (e.g. ``{"instance": "flat"}``, a paper Table 6 mug).
    Each stage's first prediction is made as its checkpoint records, ``turns``, the stages
    to ``refine``, ``in_hand`` and ``modes`` given overriding it (:func:`stage_settings`).
    """
    settings = list(settings)
    for s in settings:
        if s not in SETTINGS:
            raise ValueError(f"unknown setting {s!r}; expected some of {', '.join(SETTINGS)}")
    if not checkpoints:
        raise ValueError(f"no checkpoint given; give STAGE=CKPT for some of {STAGES[task]}")
    networks = load_stage_networks(task, checkpoints)
    seeds = range(seed, seed + episodes)
    check_test_seeds(seeds, networks)
    env_options = dict(env_options or {})
    unknown = set(refine or ()) - set(STAGES[task])
    if unknown:
        raise ValueError(f"refine: {task} has no stage {sorted(unknown)[0]!r}")
    policies = {stage: net.policy for stage, net in networks.items()}
    # each stage's settings (a bad turn count fails here, before any episode runs)
    made = {s: stage_settings(n, s, turns, refine, in_hand, modes) for s, n in policies.items()}
    refined = sorted(s for s in policies if made[s].refine and policies[s].template is not None)
    refined += [f"{s}:held" for s in refined if corrects_hold(policies[s], made[s])]
    stage_turns = {s: v.turns for s, v in made.items()}
    stage_modes = {s: v.modes for s, v in made.items() if v.modes > 1}
    fingerprint = _fingerprint(
        task, networks, n_points, env_options, stage_turns, refined, stage_modes
    )
    log = None if out is None else Path(out) / "episodes.jsonl"
    records = {}
    if log is not None:
        records, n_lines = _load_done(log, fingerprint)
        _prune_log(log, records, n_lines)

    run = _EpisodeRunner(
        task,
        policies,
        dict(turns=turns, refine=refine, in_hand=in_hand, modes=modes),
        dict(n_points=n_points, **env_options),
        fingerprint,
        log,
        None if figures is None else Path(figures),
        seed,
    )
    used = {s: [] for s in settings}
    with tqdm(total=len(settings) * episodes, desc=f"evaluate {task}", unit="episode") as bar:
        for setting in settings:
            for k in _episode_seeds(setting, seeds, records, run):
                used[setting].append(k)
                bar.update()
    chosen = [records[(s, k)] for s in settings for k in used[s]]
    report = aggregate(task, networks, settings, chosen)
    report["replaced"] = {  # the seeds of the range with no feasible layout
        s: sorted(k for k in seeds if "infeasible" in records[(s, k)])
        for s in settings
        if any("infeasible" in records[(s, k)] for k in seeds)
    }
    report.update(
        episodes_per_setting=episodes,
        first_seed=seed,
        n_points=n_points,
        env_options=env_options,
        turns=stage_turns,
        modes=stage_modes,
        refined=refined,
        wall_s=sum(e["wall_s"] for e in chosen),
    )
    if out is not None:
        write_report(report, Path(out))
    return report


@dataclass
class _EpisodeRunner:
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


def _episode_seeds(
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
            from riemann.plots import plot_stage

            title = f"{task} / {setting} (seed {seed}), {stage}"
            xyz, rgb = observation.xyz, observation.rgb
            plot_stage(policies[stage], xyz, rgb, target["pose"], action.pose, title, path)
            drawn.append(stage)

    return record


def aggregate(
    task: str, networks: dict[str, StageNetwork], settings: list[str], episodes: list[dict]
) -> dict:
    """Per setting: success and its Wilson interval, each stage's errors (over the episodes
    that reached the stage), failure reasons and predict time."""
    report = {
        "task": task,
        "checkpoints": {s: str(n.path) for s, n in networks.items()},
        "settings": {},
    }
    for setting in settings:
        eps = [e for e in episodes if e["setting"] == setting]
        wins = sum(e["success"] for e in eps)
        lo, hi = wilson_interval(wins, len(eps))
        stages = {}
        for stage in STAGES[task]:
            rows = [s for e in eps for s in e["stages"] if s["stage"] == stage]
            stages[stage] = {
                "acted_by": "network" if stage in networks else "expert",
                "reached": len(rows),
                "succeeded": sum(r["success"] for r in rows),
                "geodesic": summary([r["geodesic"] for r in rows]),
                "translation_error": summary([r["translation_error"] for r in rows]),
                "rotation_error_deg": summary([r["rotation_error_deg"] for r in rows]),
                "predict_s": summary([t for e in eps for t in e["predict_s"].get(stage, ())]),
            }
            dirs = [r["direction_error_deg"] for r in rows if r.get("direction_error_deg")]
            if dirs:
                stages[stage]["direction_error_deg"] = summary(dirs)
        report["settings"][setting] = {
            "episodes": len(eps),
            "successes": wins,
            "success_rate": wins / len(eps),
            "wilson95": [lo, hi],
            "stages": stages,
            "failures": count_failures([e["reason"] for e in eps if not e["success"]]),
            "predict_s": summary([t for e in eps for ts in e["predict_s"].values() for t in ts]),
            "seeds": [e["seed"] for e in eps],
        }
    return report


def _mean_median(summary: dict) -> tuple[str, str]:
    """A summary's mean and median, or "-" where no episode gave a value (a stage none
    reached)."""
    if not summary["n"]:
        return "-", "-"
    return f"{summary['mean']:.3f}", f"{summary['median']:.3f}"


def report_rows(report: dict) -> tuple[list[str], list[list]]:
    """The report as one row per setting: success, interval, each stage's D_geo."""
    stages = STAGES[report["task"]]
    header = ["setting", "success", "95 % interval"]
    for stage in stages:
        header += [f"{stage} D_geo mean", f"{stage} D_geo median", f"{stage} acted by"]
    header += ["predict s (median)", "failures"]
    rows = []
    for setting, r in report["settings"].items():
        lo, hi = r["wilson95"]
        row = [
            setting,
            f"{r['successes']}/{r['episodes']} ({r['success_rate']:.2f})",
            f"[{lo:.2f}, {hi:.2f}]",
        ]
        for stage in stages:
            g = r["stages"][stage]["geodesic"]
            row += [*_mean_median(g), r["stages"][stage]["acted_by"]]
        fails = "; ".join(f"{k} ({v})" for k, v in r["failures"].items()) or "none"
        row += [_mean_median(r["predict_s"])[1], fails]
        rows.append(row)
    return header, rows


def _replaced_note(replaced: dict[str, list[int]]) -> str:
    """A sentence per setting whose seeds were replaced (:func:`_episode_seeds`)."""
    notes = [
        f" {setting}: seed{'s' if len(ks) > 1 else ''} {', '.join(map(str, ks))} "
        f"{'have' if len(ks) > 1 else 'has'} no feasible layout; the next seed"
        f"{'s' if len(ks) > 1 else ''} past the range ran instead."
        for setting, ks in replaced.items()
    ]
    return "".join(notes)


def write_report(report: dict, out: Path) -> None:
    """``evaluation.json`` (everything), ``evaluation.csv`` and ``evaluation.md`` (the rows)."""
    header, rows = report_rows(report)
    write_json(out / "evaluation.json", report)
    write_csv(out / "evaluation.csv", header, rows)
    ckpts = ", ".join(f"{s}: `{p}`" for s, p in report["checkpoints"].items())
    text = (
        f"# {report['task']}: physics evaluation\n\n"
        f"{report['episodes_per_setting']} test episodes per setting (seeds "
        f"{report['first_seed']} on), {report['n_points']}-point clouds. Checkpoints: {ckpts}; "
        "the expert acts in the other stages. D_geo of a stage is measured against the "
        "expert's target for the state the policy saw, over the episodes that reached it."
        + _replaced_note(report.get("replaced") or {})
        + "\n\n"
        + markdown_table(header, rows)
        + "\n"
    )
    write_text(out / "evaluation.md", text)
