"""``python -m riemann.bench.rigid``: the equivariance claim on the simulator's own scenes.

The tables' NP setting moves the objects to new places and turns the target object in 3D,
so the cameras see other sides of it and a tipped object is grasped and held otherwise:
NP is not a rigid motion of the scene, and its D_geo beside T's mixes those changes with
the policy's equivariance. This measures the equivariance alone, on every shipped stage:
each held-out T demonstration (``data/held_out/<task>/<stage>/T``) is predicted as
recorded and after random rotations of the whole scene about the crop's centre, its
target pose turned with it. Per stage it writes the D_geo to the target as recorded and
turned, their ratio (the claim: within 1.2x), and the gap between the turned scene's
prediction and the turned prediction (what the voxel grid, the sampling and the k-nearest
edges, taken in the turned frame, leave of exact equivariance). The scene is first cut to
the ball the crop keeps in every orientation, so both readings see the same points.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from riemann.data.demo import Demo, list_demos, read_demo
from riemann.files import write_json, write_text
from riemann.geometry import geodesic_distance
from riemann.policy.contract import ScenePolicy
from riemann.policy.turns import turn

CLAIM = 1.2  # the bound on NP's D_geo against T's


@dataclass(frozen=True)
class RigidErrors:
    """D_geo (radians + metres) of each prediction to its target, as recorded and turned
    ((N,) and (N, K)), and between the turned scene's prediction and the turned one."""

    recorded: np.ndarray
    turned: np.ndarray
    gap: np.ndarray

    def ratio(self) -> float:
        """Mean D_geo turned over mean D_geo as recorded."""
        return float(self.turned.mean() / self.recorded.mean())


def _motion(rotation: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """The 4x4 pose of :func:`~riemann.policy.turns.turn` by ``rotation`` about ``centre``."""
    g = np.eye(4)
    g[:3, :3] = rotation
    g[:3, 3] = centre - rotation @ centre
    return g


def rigid_errors(
    policy: ScenePolicy, demos: list[Demo], motions: int, seed: int = 0, refine: bool = True
) -> RigidErrors:
    """Predict each demo's scene as recorded and after ``motions`` random rotations about
    the crop's centre (seeded), with ``turns=1`` (the networks once; turns average over
    fixed turns, which a motion of the scene does not commute with)."""
    config = policy.config.preprocess
    centre = np.asarray(config.crop_center, dtype=np.float64)
    radius = np.inf if config.crop_side is None else config.crop_side / 2
    rotations = Rotation.random(len(demos) * motions, random_state=seed).as_matrix()
    recorded, turned, gap = [], [], []
    for i, demo in enumerate(tqdm(demos, desc="rigid motions", leave=False)):
        keep = np.linalg.norm(demo.xyz - centre, axis=1) <= radius
        xyz, rgb = demo.xyz[keep], demo.rgb[keep]
        pose = policy.predict(xyz, rgb, turns=1, refine=refine)["pose"]
        recorded.append(geodesic_distance(demo.pose, pose))
        row, row_gap = [], []
        for R in rotations[i * motions : (i + 1) * motions]:
            g = _motion(R, centre)
            moved = policy.predict(turn(xyz, R, centre), rgb, turns=1, refine=refine)["pose"]
            row.append(geodesic_distance(g @ demo.pose, moved))
            row_gap.append(geodesic_distance(g @ pose, moved))
        turned.append(row)
        gap.append(row_gap)
    return RigidErrors(np.array(recorded, float), np.array(turned, float), np.array(gap, float))


def report(rows: list[dict], command: str) -> str:
    """The Markdown table of :func:`main`'s rows."""
    lines = [
        "# The equivariance claim on the simulator's scenes",
        "",
        f"`{command}`: held-out T demonstrations of each shipped stage, predicted as",
        "recorded and after random rotations of the whole scene about the crop's centre",
        "(`riemann/bench/rigid.py`). D_geo means (medians); the ratio is turned over",
        f"recorded (the claim: within {CLAIM}x); the gap is D_geo between the turned",
        "scene's prediction and the turned prediction.",
        "",
        "| stage | demos x turns | refined | D_geo recorded | D_geo turned | ratio | gap mean "
        "| gap max |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['task']} {r['stage']} | {r['demos']} x {r['motions']} | "
            f"{'yes' if r['refine'] else 'no'} | {r['recorded_mean']:.3f} "
            f"({r['recorded_median']:.3f}) | {r['turned_mean']:.3f} ({r['turned_median']:.3f}) | "
            f"{r['ratio']:.2f} | {r['gap_mean']:.3f} | {r['gap_max']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(
        prog="python -m riemann.bench.rigid", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--checkpoints", type=Path, default=Path("results/checkpoints"))
    ap.add_argument("--data", type=Path, default=Path("data/held_out"))
    ap.add_argument("--motions", type=int, default=4, help="random rotations per demo")
    ap.add_argument("--out", type=Path, default=Path("results/bench/rigid_motion.md"))
    args = ap.parse_args(argv)
    from riemann.policy import load_policy
    from riemann.sim.settings import STAGES

    rows = []
    for task, stages in STAGES.items():
        for stage in stages:
            ckpt, folder = args.checkpoints / task / f"{stage}.ckpt", args.data / task / stage / "T"
            if not ckpt.is_file() or not list_demos(folder):
                continue
            policy = load_policy(ckpt)
            demos = [read_demo(p) for p in list_demos(folder)]
            for refine in (False, True) if policy.template is not None else (False,):
                e = rigid_errors(policy, demos, args.motions, refine=refine)
                rows.append(
                    {
                        "task": task,
                        "stage": stage,
                        "refine": refine,
                        "demos": len(demos),
                        "motions": args.motions,
                        "recorded_mean": float(e.recorded.mean()),
                        "recorded_median": float(np.median(e.recorded)),
                        "turned_mean": float(e.turned.mean()),
                        "turned_median": float(np.median(e.turned)),
                        "ratio": e.ratio(),
                        "gap_mean": float(e.gap.mean()),
                        "gap_max": float(e.gap.max()),
                    }
                )
                print(rows[-1], flush=True)
    command = " ".join(["python -m riemann.bench.rigid", *(sys.argv[1:] if argv is None else argv)])
    text = report(rows, command)
    write_text(args.out, text)
    write_json(args.out.with_suffix(".json"), rows)
    print(text)
    return rows


if __name__ == "__main__":
    main()
