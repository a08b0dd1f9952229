"""Generate simulated demonstrations with the scripted expert.

    python -m riemann.demos --task mug_on_rack --setting T --episodes 10 --seed 0 --out data/

For every episode seed ``seed .. seed + episodes - 1`` and every stage in order: observe
the scene, take the expert's target, write it as ``<out>/<task>/<stage>/<setting>/
episode_XXXXXX.npz`` (see :mod:`riemann.data.demo`), then execute it in physics so the
next stage sees the state the expert left. An episode whose expert action fails in physics
keeps the stages written before the failure and is reported at the end. Use seeds 0 to
99 999 for demonstrations; 100 000 and above are the test seeds (see :mod:`riemann.sim`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from riemann.data.demo import Demo, demo_dir, demo_filename, write_demo
from riemann.sim import SETTINGS, TASKS, RenderDeviceError, make


def generate(
    task: str,
    setting: str,
    episodes: int,
    seed: int,
    out: Path,
    n_points: int = 8192,
    mesh: str | None = None,
    instance: str | None = None,
) -> tuple[int, list[str]]:
    """Write the demonstrations; returns (files written, failure messages)."""
    written, failures = 0, []
    for s in tqdm(range(seed, seed + episodes), desc=f"{task}/{setting}", unit="episode"):
        env = make(task, setting, s, n_points=n_points, user_mesh=mesh, instance=instance)
        for stage in env.stages:
            xyz, rgb = env.observe()
            target = env.expert(stage)
            write_demo(
                demo_dir(out, task, stage, setting) / demo_filename(s),
                Demo(xyz, rgb, target["pose"], target["direction"], env.meta(stage)),
            )
            written += 1
            direction = env.expert_direction() if stage == "turn" else target["direction"]
            res = env.execute(stage, target["pose"], direction)
            if not res["success"]:
                failures.append(f"seed {s} {stage}: {res['reason']}")
                break
    return written, failures


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m riemann.demos", description="Generate simulated demonstrations."
    )
    ap.add_argument("--task", required=True, choices=TASKS)
    ap.add_argument("--setting", default="T", choices=SETTINGS)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0, help="first episode seed (demos: 0..99999)")
    ap.add_argument("--out", type=Path, default=Path("data"))
    ap.add_argument("--points", type=int, default=8192, help="points per cloud")
    ap.add_argument(
        "--mesh",
        default=None,
        help="a mesh file to use as the target object, in its canonical frame",
    )
    ap.add_argument(
        "--instance", default=None, help="force a named target instance (e.g. a Table 6 mug)"
    )
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes must be at least 1, got {args.episodes}")
    try:
        written, failures = generate(
            args.task,
            args.setting,
            args.episodes,
            args.seed,
            args.out,
            args.points,
            args.mesh,
            args.instance,
        )
    except (RenderDeviceError, FileNotFoundError, ValueError) as e:
        # A missing driver or robot asset, a bad mesh file or instance: say so, no traceback.
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {written} demonstration files under {args.out / args.task}")
    for f in failures:
        print(f"expert failed in physics: {f}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
