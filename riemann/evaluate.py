"""``python -m riemann.evaluate``: a trained policy in physics, or on demonstration files.

In physics (paper Tables 1-2)::

    python -m riemann.evaluate --task mug_on_rack --checkpoints pick=P.ckpt place=Q.ckpt \
        --settings T NI NP DO ALL --episodes 20 --seed 100000 --out results/eval/mug_on_rack

runs each test episode with the policy acting in every stage it has a checkpoint for (the
expert in the others; each stage's first prediction made as its checkpoint records, the
table row's settings for a shipped one; ``--turns``, ``--refine``, ``--no-refine`` and
``--no-in-hand`` override them) and writes success with Wilson intervals, per-stage geodesic
errors, failure reasons and predict times (:mod:`riemann.evaluation`); a rerun resumes.

Offline, on demonstration files::

    python -m riemann.evaluate --checkpoint CKPT --demos DIR [DIR ...] --out r.json

Each demonstration's expert pose is the ground truth for the scene it holds
(:mod:`riemann.evaluation.offline`, which says which network an error comes from).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from riemann.evaluation.networks import parse_checkpoints
from riemann.evaluation.offline import evaluate_demos, figure_of, summary_line
from riemann.files import write_json
from riemann.policy import load_policy


def parser() -> argparse.ArgumentParser:
    from riemann.sim import SETTINGS, TASKS, TEST_SEED_START

    parser = argparse.ArgumentParser(
        prog="python -m riemann.evaluate", description=__doc__.splitlines()[0]
    )
    physics = parser.add_argument_group("in physics")
    physics.add_argument("--task", choices=TASKS)
    physics.add_argument("--checkpoints", nargs="+", metavar="STAGE=CKPT")
    physics.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=SETTINGS)
    physics.add_argument("--episodes", type=int, default=20, help="per setting")
    physics.add_argument("--seed", type=int, default=TEST_SEED_START, help="first test seed")
    physics.add_argument("--figures", help="folder for one figure per setting")
    physics.add_argument(
        "--user-mesh",
        type=Path,
        help="a mesh file as the target object (metres, the task's canonical object frame: "
        "riemann.assets); the expert finds its targets on the mesh's own geometry",
    )
    physics.add_argument(
        "--turns",
        type=int,
        help="turns of the scene a stage's first prediction averages (default: as each "
        "checkpoint records, riemann.policy.settings)",
    )
    physics.add_argument(
        "--refine",
        nargs="+",
        metavar="STAGE",
        help="the stages whose poses the checkpoint's registration template refines "
        "(riemann.policy.registration; default: as each checkpoint records)",
    )
    physics.add_argument("--no-refine", action="store_true", help="refine no stage")
    physics.add_argument(
        "--modes",
        type=int,
        help="read each stage's first prediction from this many modes of phi, for "
        "registration to choose between (default: as each checkpoint records)",
    )
    physics.add_argument(
        "--no-in-hand",
        dest="in_hand",
        action="store_false",
        default=None,
        help="do not move a refined place by how the object sits in the hand",
    )
    offline = parser.add_argument_group("on demonstration files")
    offline.add_argument("--checkpoint", help="a training checkpoint (.ckpt)")
    offline.add_argument("--demos", nargs="+", help="folders of demo files")
    offline.add_argument("--figure", help="PNG: the first episode of each folder, frames drawn")
    parser.add_argument("--out", help="physics: a folder; demos: a JSON file")
    return parser


def main(argv: list[str] | None = None) -> dict:
    ap = parser()
    args = ap.parse_args(argv)
    if args.task is not None:
        return in_physics(args, ap)
    if not (args.checkpoint and args.demos):
        ap.error("give --task and --checkpoints (physics) or --checkpoint and --demos")
    return on_demos(args)


def in_physics(args: argparse.Namespace, parser: argparse.ArgumentParser) -> dict:
    """``--task``: the evaluation in physics, its rows printed; its report."""
    from riemann.evaluation.physics import evaluate_in_physics
    from riemann.evaluation.reports import report_rows
    from riemann.tables import markdown_table

    if not args.checkpoints:
        parser.error("--task needs --checkpoints STAGE=CKPT [STAGE=CKPT ...]")
    if args.episodes < 1:
        parser.error(f"--episodes must be at least 1, got {args.episodes}")
    try:
        report = evaluate_in_physics(
            args.task,
            parse_checkpoints(args.checkpoints),
            args.settings,
            args.episodes,
            args.seed,
            args.out,
            figures=args.figures,
            env_options=None if args.user_mesh is None else {"user_mesh": str(args.user_mesh)},
            turns=args.turns,
            refine=() if args.no_refine else args.refine,
            in_hand=args.in_hand,
            modes=args.modes,
        )
    except ValueError as e:  # bad checkpoint, stage or seeds: nothing was written
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from e
    print(markdown_table(*report_rows(report)))
    return report


def on_demos(args: argparse.Namespace) -> dict:
    """``--checkpoint`` and ``--demos``: the policy scored on each folder, a line each;
    the results (and their figure and JSON file where asked for)."""
    policy = load_policy(args.checkpoint)
    results = {str(d): evaluate_demos(policy, d) for d in args.demos}
    for d, r in results.items():
        print(f"{d}: {summary_line(r)}")
    if args.figure:
        figure_of(results, args.figure)
    if args.out:
        write_json(
            args.out,
            {d: {k: v for k, v in r.items() if k != "example"} for d, r in results.items()},
        )
    return results


if __name__ == "__main__":
    main()
