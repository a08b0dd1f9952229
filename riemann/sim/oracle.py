"""The oracle table: the expert's own actions executed in physics, and perturbed ones.

``python -m riemann.sim.oracle`` runs, for every task and setting, the test episodes
(seeds from 100 000) with the expert's actions, counts the target object's points in
each episode's first cloud (from the renderer's segmentation), times observations and
executions, then runs setting T with one stage's expert pose perturbed by 3 cm (random
direction) or 30 degrees (random axis through the TCP). It writes
``results/sim/oracle.md`` and ``oracle.json`` and one fused-cloud figure per task and
setting, ``results/figures/sim_<task>_<setting>.png``.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from riemann.files import write_json, write_text
from riemann.sim.env import make
from riemann.sim.runner import PERTURBATIONS, Expert, Observation, PerturbedExpert, run_episode
from riemann.sim.settings import SETTINGS, TASKS, TEST_SEED_START


def save_cloud_figure(
    xyz: np.ndarray, rgb: np.ndarray, target: np.ndarray, title: str, path: Path
) -> None:
    """The whole cloud in its own colours, and a close-up around the target object.

    ``target``: (N,) bool, the points the renderer's segmentation puts on the target.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 5.5))
    centre = xyz[target].mean(axis=0) if target.any() else xyz.mean(axis=0)
    near = np.linalg.norm(xyz - centre, axis=1) < 0.3
    views = (
        (xyz, rgb, f"{title}: {len(xyz)} points"),
        (xyz[near], rgb[near], f"within 0.3 m of the target ({int(target.sum())} points on it)"),
    )
    for i, (pts, col, name) in enumerate(views):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        ax.scatter(*pts.T, c=col, s=1.5 if i == 0 else 6, linewidths=0)
        ax.view_init(38, -70)
        ax.set_box_aspect(np.maximum(np.ptp(pts, axis=0), 1e-3))
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def markdown(report: dict) -> str:
    """The oracle tables as Markdown."""
    n = report["episodes"]
    lines = [
        "# Simulated benchmark: oracle (expert) results",
        "",
        f"Expert actions executed in SAPIEN physics, {n} test episodes per task and "
        f"setting (seeds {TEST_SEED_START} to {TEST_SEED_START + n - 1}). Produced by "
        "`python -m riemann.sim.oracle`.",
        "",
        "## Success (episodes where every stage succeeded)",
        "",
        "| task | " + " | ".join(SETTINGS) + " |",
        "|---|" + "---|" * len(SETTINGS),
    ]
    for task in report["oracle"]:
        row = [f"{report['oracle'][task][s]['successes']}/{n}" for s in SETTINGS]
        lines.append(f"| {task} | " + " | ".join(row) + " |")
    lines += [
        "",
        "## Target-object points per cloud (first stage, renderer segmentation)",
        "",
        "8192 points per cloud; the known static geometry gets fixed shares, the table "
        "(slab, steps, pedestal; by its geometry) 15 % and the robot arm (within 6 mm of "
        "its model at its joint state) 10 %, and the rest of the scene (receivers, "
        "objects) the remainder, each by farthest-point sampling (see "
        "`riemann/sim/cameras.py`). With one plain FPS over the whole cloud "
        "(`table_share=None`) the earlier, slimmer plane kept about 70 points and the mug "
        "about 190.",
        "",
        "| task | " + " | ".join(SETTINGS) + " |",
        "|---|" + "---|" * len(SETTINGS),
    ]
    for task in report["oracle"]:
        row = [
            f"min {report['oracle'][task][s]['target_points_min']} / median "
            f"{report['oracle'][task][s]['target_points_median']:.0f}"
            for s in SETTINGS
        ]
        lines.append(f"| {task} | " + " | ".join(row) + " |")
    pn = report["perturbed_episodes"]
    lines += [
        "",
        f"## Perturbed expert actions, setting T ({pn} episodes each)",
        "",
        "Failure rate of the whole task when the expert's pose for one stage (or for every "
        "stage: `all`) is moved 3 cm in a random direction or turned 30 degrees about a "
        "random axis through the TCP. For `turn`, 30 degrees turns the direction at every "
        "control step and 3 cm changes nothing (the turn starts where the grasp left the "
        "hand), so its 3 cm rate is that of the unperturbed expert.",
        "",
        "| task | perturbed stage | 3 cm failure rate | 30 deg failure rate |",
        "|---|---|---|---|",
    ]
    for task, stages in report["perturbed"].items():
        for stage, rates in stages.items():
            lines.append(f"| {task} | {stage} | {rates['3cm']:.2f} | {rates['30deg']:.2f} |")
    t = report["timing"]
    lines += [
        "",
        "## Timing on this machine (CPU, medians)",
        "",
        f"- observation (render 6 views + fuse + crop + sample {t['n_points']}), after "
        f"the first frame: median {t['observe_median_s']:.2f} s, max "
        f"{t['observe_max_s']:.2f} s over {t['observe_count']} observations",
        f"- first frame of a process (shader build): {t['first_frame_s']:.1f} s",
        f"- one episode's execution (all stages, physics): median "
        f"{t['execute_median_s']:.2f} s, max {t['execute_max_s']:.2f} s",
        f"- building an episode (scene, settling, re-draws): median {t['make_median_s']:.2f} s",
        "",
    ]
    fails = [
        f"- {task}/{s} seed {e['seed']}: {e['reason']}"
        for task in report["oracle"]
        for s in SETTINGS
        for e in report["oracle"][task][s]["episodes"]
        if not e["success"]
    ]
    lines += ["## Oracle failures", "", *(fails or ["none"]), ""]
    return "\n".join(lines)


def merged(path: Path, report: dict) -> dict:
    """``report`` with the rows of the tasks it did not run kept from the one at ``path``,
    so that ``--tasks turn_faucet`` re-measures one task without dropping the others
    (the timing is this run's)."""
    if not path.exists():
        return report
    old = json.loads(path.read_text())
    if (old.get("episodes"), old.get("perturbed_episodes")) != (
        report["episodes"],
        report["perturbed_episodes"],
    ):
        return report  # another episode count: the old rows are not comparable
    for part in ("oracle", "perturbed"):
        report[part] = {**old.get(part, {}), **report[part]}
        report[part] = {t: report[part][t] for t in TASKS if t in report[part]}
    return report


@dataclass
class _Clock:
    """The times the oracle table reports: building a scene, observing it (the very first
    observation apart: it pays for the renderer's start), executing an episode."""

    make_s: list[float] = field(default_factory=list)
    observe_s: list[float] = field(default_factory=list)
    execute_s: list[float] = field(default_factory=list)
    first_s: float | None = None

    def observed(self, seconds: float) -> None:
        if self.first_s is None:
            self.first_s = seconds
        else:
            self.observe_s.append(seconds)

    def summary(self) -> dict:
        return {
            "n_points": 8192,
            "first_frame_s": self.first_s,
            "observe_count": len(self.observe_s),
            "observe_median_s": float(np.median(self.observe_s)),
            "observe_max_s": float(np.max(self.observe_s)),
            "execute_median_s": float(np.median(self.execute_s)),
            "execute_max_s": float(np.max(self.execute_s)),
            "make_median_s": float(np.median(self.make_s)),
        }


def oracle_episode(task: str, setting: str, seed: int, clock: _Clock, figure: Path | None) -> dict:
    """One test episode with the expert's actions: its record, the target's points in its
    first cloud; the first cloud drawn to ``figure`` when given."""
    t0 = time.perf_counter()
    env = make(task, setting, seed)
    clock.make_s.append(time.perf_counter() - t0)
    observation = Observation(env)
    on_target = observation.target_mask
    clock.observed(observation.seconds)
    n_target = int(on_target.sum())
    if figure is not None:
        title = f"{task} / {setting} (seed {seed})"
        save_cloud_figure(observation.xyz, observation.rgb, on_target, title, figure)
    ep = run_episode(env, Expert(env)).to_dict()
    clock.execute_s.append(ep["execute_s"])
    return {"seed": seed, "attempt": env.attempt, "target_points": n_target, **ep}


def run_oracle(tasks: list[str], episodes: int, figures: Path, clock: _Clock) -> dict:
    """Per task and setting: the expert's successes over ``episodes`` test episodes, the
    target's points, each episode's record."""
    out: dict = {}
    seeds = range(TEST_SEED_START, TEST_SEED_START + episodes)
    bar = tqdm(total=len(tasks) * len(SETTINGS) * episodes, desc="oracle")
    for task in tasks:
        out[task] = {}
        for setting in SETTINGS:
            records = []
            for seed in seeds:
                figure = figures / f"sim_{task}_{setting}.png" if seed == seeds[0] else None
                records.append(oracle_episode(task, setting, seed, clock, figure))
                bar.update()
            pts = [e["target_points"] for e in records]
            out[task][setting] = {
                "successes": sum(e["success"] for e in records),
                "target_points_min": int(min(pts)),
                "target_points_median": float(np.median(pts)),
                "episodes": records,
            }
    bar.close()
    return out


def run_perturbed(tasks: list[str], episodes: int) -> dict:
    """Per task, stage (and ``all``) and kind of perturbation: the share of ``episodes``
    episodes of setting T that fail with that stage's expert pose perturbed."""
    out: dict = {}
    for task in tasks:
        out[task] = {}
        for stage in (*make(task, "T", TEST_SEED_START).stages, "all"):
            rates = {}
            for kind in PERTURBATIONS:
                rng = np.random.default_rng([TASKS.index(task), len(kind), len(stage)])
                fails = 0
                for seed in tqdm(
                    range(TEST_SEED_START, TEST_SEED_START + episodes),
                    desc=f"perturbed {task} {stage} {kind}",
                    leave=False,
                ):
                    env = make(task, "T", seed)
                    fails += not run_episode(env, PerturbedExpert(env, stage, kind, rng)).success
                rates[kind] = fails / episodes
            out[task][stage] = rates
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--perturbed-episodes", type=int, default=20)
    ap.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    ap.add_argument("--out", type=Path, default=Path("results/sim"))
    ap.add_argument("--figures", type=Path, default=Path("results/figures"))
    args = ap.parse_args(argv)

    clock = _Clock()
    report: dict = {
        "episodes": args.episodes,
        "perturbed_episodes": args.perturbed_episodes,
        "oracle": run_oracle(args.tasks, args.episodes, args.figures, clock),
        "perturbed": run_perturbed(args.tasks, args.perturbed_episodes),
        "timing": clock.summary(),
    }
    report = merged(args.out / "oracle.json", report)
    write_json(args.out / "oracle.json", report)
    write_text(args.out / "oracle.md", markdown(report))
    print(markdown(report))


if __name__ == "__main__":
    main()
