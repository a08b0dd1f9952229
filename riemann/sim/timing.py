"""Timing of the simulator on this machine: observation and episode execution.

``python -m riemann.sim.timing`` builds a few test episodes of every task, renders one
warm-up frame (the process's shader build), then times ``observe()`` (render six views,
fuse, crop, sample) and one expert episode's ``execute`` calls, and writes the medians to
``results/sim/timing.md`` together with the machine's load, since other jobs on a shared
machine slow every number down.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from riemann.files import write_text
from riemann.sim.env import make
from riemann.sim.runner import Expert, run_episode
from riemann.sim.settings import TASKS, TEST_SEED_START


def measure(episodes: int, repeats: int) -> dict:
    """Seconds per observation and per episode execution, per task, after a warm-up."""
    t0 = time.perf_counter()
    make(TASKS[0], "T", TEST_SEED_START).observe()
    out: dict = {"first_frame_s": time.perf_counter() - t0, "tasks": {}}
    for task in TASKS:
        obs, exe = [], []
        for seed in range(TEST_SEED_START, TEST_SEED_START + episodes):
            env = make(task, "T", seed)
            for _ in range(repeats):
                t = time.perf_counter()
                env.observe()
                obs.append(time.perf_counter() - t)
            exe.append(run_episode(env, Expert(env)).execute_s)
        out["tasks"][task] = {"observe_s": obs, "execute_s": exe}
    return out


def markdown(result: dict, load: tuple[float, float, float]) -> str:
    """The timing table as Markdown."""
    lines = [
        "# Simulator timing on this machine",
        "",
        f"CPU only, {os.cpu_count()} cores, load average {load[0]:.1f} / {load[1]:.1f} / "
        f"{load[2]:.1f} at the start (other jobs share the cores). Produced by "
        "`python -m riemann.sim.timing`.",
        "",
        f"First frame of a process (shader build): {result['first_frame_s']:.1f} s.",
        "",
        "| task | observation median (s) | max (s) | n | execution median (s) | max (s) |",
        "|---|---|---|---|---|---|",
    ]
    for task, t in result["tasks"].items():
        o, e = np.array(t["observe_s"]), np.array(t["execute_s"])
        lines.append(
            f"| {task} | {np.median(o):.2f} | {o.max():.2f} | {len(o)} | "
            f"{np.median(e):.2f} | {e.max():.2f} |"
        )
    every = np.concatenate([t["observe_s"] for t in result["tasks"].values()])
    lines += ["", f"All observations: median {np.median(every):.2f} s.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("results/sim/timing.md"))
    args = ap.parse_args(argv)
    load = os.getloadavg()
    text = markdown(measure(args.episodes, args.repeats), load)
    write_text(args.out, text)
    print(text)


if __name__ == "__main__":
    main()
