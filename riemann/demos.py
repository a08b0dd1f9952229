"""Generate simulated demonstrations with the scripted expert.

    python -m riemann.demos --task mug_on_rack --setting T --episodes 10 --seed 0 --out data/

For every episode seed ``seed .. seed + episodes - 1`` the expert runs the episode and
each stage's scene and target are written under ``<out>/<task>/<stage>/<setting>/``
(:mod:`riemann.sim.recording`); the episodes whose expert failed in physics are reported
at the end. Demonstration seeds are 0 to 99 999 (100 000 and above are evaluation's).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from riemann.sim import SETTINGS, TASKS, RenderDeviceError
from riemann.sim.recording import generate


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
