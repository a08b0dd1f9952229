"""``python -m riemann.evaluate``: a trained policy in physics, or on demonstration files.

In physics (paper Tables 1-2)::

    python -m riemann.evaluate --task mug_on_rack --checkpoints pick=P.ckpt place=Q.ckpt \
        --settings T NI NP DO ALL --episodes 20 --seed 100000 --out results/eval/mug_on_rack

runs each test episode with the policy acting in every stage it has a checkpoint for (the
expert in the others; each stage's first prediction made as its checkpoint records, the
table row's settings for a shipped one; ``--turns``, ``--refine``, ``--no-refine`` and
``--no-in-hand`` override them) and writes success with Wilson intervals, per-stage geodesic
errors, failure reasons and predict times (:mod:`riemann.rollout`); a rerun resumes.

Offline, on demonstration files::

    python -m riemann.evaluate --checkpoint CKPT --demos DIR [DIR ...] --out r.json

Each demonstration's expert pose is the ground truth for the scene it holds, so the mean
geodesic distance over a folder of held-out episodes measures the policy directly, and
:func:`stage_errors` says which network an error comes from.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from riemann.data.demo import Demo, list_demos, read_demo
from riemann.files import write_json
from riemann.geometry import geodesic_distance, rotation_angle
from riemann.policy import ScenePolicy, TeacherForcing, load_policy


def stage_errors(policy: ScenePolicy, demo: Demo) -> tuple[dict[str, float], np.ndarray]:
    """Where a prediction goes wrong: each stage's error, alone and given true inputs,
    and the predicted pose (4x4, what ``policy.predict`` returns).

    ``saliency_error`` (phi's point, metres, from the point it aims at: the target or,
    with ``anchor: true``, the anchor); ``translation_error`` and
    ``rotation_error_deg`` of the whole policy; ``translation_error_true_roi`` (psi1 on
    the ROI around the true point, the anchor for ``anchor: true``) and
    ``rotation_error_deg_true_pool`` (psi2 pooled at the true point): the gap between a
    stage's error and its given-true-input error is what the stage before it costs.
    The last two only for a policy with ``teacher_forcing`` (RiEMann, not the baseline).
    """
    xyz, rgb = policy.preprocess(demo.xyz, demo.rgb)
    param = next(policy.parameters())
    to = dict(dtype=param.dtype, device=param.device)
    cloud = ([torch.as_tensor(xyz, **to)], [torch.as_tensor(rgb, **to)])
    target = torch.as_tensor(demo.pose, **to)[None]
    t = target[:, :3, 3]
    forced = policy.teacher_forcing
    # the target, or with anchor: true the anchor
    ref = policy.reference_point(target) if forced else t
    with torch.no_grad():
        full = policy(*cloud)
        if forced:
            true_roi = policy(*cloud, teacher=TeacherForcing(roi_center=ref))
            true_pool = policy(*cloud, teacher=TeacherForcing.on(ref, pool=True))

    def degrees(out) -> float:
        return float(rotation_angle(target[0, :3, :3], out.rotation[0])) * 180 / np.pi

    def metres(point: torch.Tensor, true: torch.Tensor = t) -> float:
        return float((point[0] - true[0]).norm())

    pose = full.pose[0].double().cpu().numpy()
    errors = {
        "geodesic": float(geodesic_distance(demo.pose, pose)),
        "saliency_error": metres(full.saliency_point, ref),
        "translation_error": metres(full.translation),
        "rotation_error_deg": degrees(full),
    }
    if forced:
        errors["translation_error_true_roi"] = metres(true_roi.translation)
        errors["rotation_error_deg_true_pool"] = degrees(true_pool)
    return errors, pose


def evaluate_demos(policy: ScenePolicy, directory: str | Path) -> dict:
    """Per-episode geodesic distance and :func:`stage_errors`; means over the folder.

    The first episode's scene and poses are kept under ``"example"`` for figures.
    """
    episodes, example = [], None
    for path in tqdm(list_demos(directory), desc=f"evaluate {Path(directory).name}", leave=False):
        demo = read_demo(path)
        errors, pose = stage_errors(policy, demo)
        episodes.append({"file": path.name, **errors})
        if example is None:
            example = (demo.xyz, demo.rgb, demo.pose, pose)
    keys = [k for k in episodes[0] if k != "file"]
    means = {f"mean_{k}": float(np.mean([e[k] for e in episodes])) for k in keys}
    return {
        "directory": str(directory),
        "episodes": episodes,
        "example": example,
        **means,
        "median_geodesic": float(np.median([e["geodesic"] for e in episodes])),
    }


def summary_line(r: dict) -> str:
    """One line of an :func:`evaluate_demos` result: the means, stage by stage (with the
    given-true-input errors where the policy has them)."""
    roi, pool = "mean_translation_error_true_roi", "mean_rotation_error_deg_true_pool"
    return (
        f"{len(r['episodes'])} episodes, mean geodesic {r['mean_geodesic']:.4f}; "
        f"saliency {100 * r['mean_saliency_error']:.1f} cm, translation "
        f"{100 * r['mean_translation_error']:.1f} cm"
        + (f" ({100 * r[roi]:.1f} with the true ROI)" if roi in r else "")
        + f", rotation {r['mean_rotation_error_deg']:.1f} deg"
        + (f" ({r[pool]:.1f} pooled at the true point)" if pool in r else "")
    )


def parse_checkpoints(items: list[str]) -> dict[str, str]:
    """``["pick=a.ckpt", "place=b.ckpt"]`` -> ``{"pick": "a.ckpt", "place": "b.ckpt"}``."""
    out = {}
    for item in items:
        stage, sep, path = item.partition("=")
        if not sep or not stage or not path:
            raise ValueError(f"--checkpoints takes STAGE=CKPT items, got {item!r}")
        if stage in out:
            raise ValueError(f"--checkpoints names stage {stage!r} twice")
        out[stage] = path
    return out


def main(argv: list[str] | None = None) -> dict:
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
    args = parser.parse_args(argv)
    if args.task is not None:
        from riemann.rollout import evaluate_in_physics, report_rows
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
    if not (args.checkpoint and args.demos):
        parser.error("give --task and --checkpoints (physics) or --checkpoint and --demos")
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


def figure_of(results: dict, path: str | Path) -> Path:
    """True (solid) and predicted (dashed) frames on each folder's first episode, and
    every episode's geodesic distance."""
    from riemann.plots import plot_predictions

    scenes = [
        (*r["example"], f"{Path(d).name}: D_geo {r['episodes'][0]['geodesic']:.3f}")
        for d, r in results.items()
    ]
    errors = [[e["geodesic"] for e in r["episodes"]] for r in results.values()]
    return plot_predictions(scenes, path, errors=errors)


if __name__ == "__main__":
    main()
