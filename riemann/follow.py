"""``python -m riemann.follow --checkpoint CKPT [--task mug_on_rack] [--stage pick]``:
near-real-time following in the simulator (the paper reports 5.4 FPS on its GPU).

The target object moves along a path, a circle of ``--radius`` on the table while it turns
about the vertical by up to ``--turn`` degrees, and the policy re-predicts its stage's pose
from each new observation. Reported: frames per second of the policy (pre-processing and
networks: what a robot pays once its camera has delivered the cloud), the simulator's
render time apart, and the tracking D_geo against the expert's target for every frame;
``results/following/<task>.json`` and a figure ``results/figures/following_<task>.png``
(D_geo over time, and the predicted and expert TCP paths seen from above).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from riemann.files import write_json
from riemann.geometry import geodesic_distance, rotation_about_z
from riemann.sim import make
from riemann.sim.builder import physx_body, to_matrix, to_sapien


def path_pose(start: np.ndarray, k: int, frames: int, radius: float, turn_deg: float) -> np.ndarray:
    """Frame ``k`` of the path: ``start`` moved around a circle of ``radius`` in the table
    plane (back where it began at the end) and turned about the vertical by up to
    ``turn_deg`` (a sine, so it turns both ways)."""
    phase = 2 * np.pi * k / frames
    yaw = np.deg2rad(turn_deg) * np.sin(phase)
    T = start.copy()
    T[:3, :3] = rotation_about_z(yaw).numpy() @ start[:3, :3]
    T[:2, 3] = start[:2, 3] + radius * np.array([np.sin(phase), 1 - np.cos(phase)])
    return T


def follow(
    checkpoint: str | Path,
    task: str = "mug_on_rack",
    stage: str | None = None,
    frames: int = 60,
    seed: int = 100000,
    radius: float = 0.08,
    turn_deg: float = 60.0,
) -> dict:
    """Move the target along the path, predict at every frame; per-frame records."""
    from riemann.policy import load_policy

    policy = load_policy(checkpoint)
    env = make(task, "T", seed)
    stage = stage or env.task.stages[0]
    body = physx_body(env.task.target_entity)
    start = to_matrix(env.task.target_entity.pose)
    records = []
    for k in tqdm(range(frames), desc=f"follow {task}", unit="frame"):
        body.set_entity_pose(to_sapien(path_pose(start, k, frames, radius, turn_deg)))
        t0 = time.perf_counter()
        xyz, rgb = env.observe()
        t1 = time.perf_counter()
        predicted = policy.predict(xyz, rgb)["pose"]
        t2 = time.perf_counter()
        target = env.expert(stage)["pose"]
        records.append(
            {
                "frame": k,
                "geodesic": float(geodesic_distance(target, predicted)),
                "predict_s": t2 - t1,
                "observe_s": t1 - t0,
                "predicted_xyz": predicted[:3, 3].tolist(),
                "expert_xyz": target[:3, 3].tolist(),
            }
        )
    predict = np.array([r["predict_s"] for r in records[1:]])  # frame 0 warms up
    geodesic = np.array([r["geodesic"] for r in records])
    return {
        "task": task,
        "stage": stage,
        "checkpoint": str(checkpoint),
        "frames": frames,
        "path": {"radius_m": radius, "turn_deg": turn_deg, "seed": seed},
        "fps_policy": float(1 / np.median(predict)),
        "predict_s_median": float(np.median(predict)),
        "observe_s_median": float(np.median([r["observe_s"] for r in records[1:]])),
        "geodesic_mean": float(geodesic.mean()),
        "geodesic_median": float(np.median(geodesic)),
        "geodesic_max": float(geodesic.max()),
        "records": records,
    }


def figure(result: dict, path: Path) -> Path:
    import matplotlib.pyplot as plt

    from riemann.evaluation.plots import save

    records = result["records"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    a.plot([r["frame"] for r in records], [r["geodesic"] for r in records])
    a.set_xlabel("frame")
    a.set_ylabel("D_geo to the expert's target")
    a.set_title(f"{result['task']} {result['stage']}: {result['fps_policy']:.1f} FPS (policy)")
    for key, label in (("expert_xyz", "expert"), ("predicted_xyz", "predicted")):
        xy = np.array([r[key] for r in records])
        b.plot(xy[:, 0], xy[:, 1], "o-" if label == "predicted" else "-", ms=3, label=label)
    b.set_aspect("equal")
    b.set_xlabel("x (m)")
    b.set_ylabel("y (m)")
    b.legend()
    b.set_title("TCP path from above")
    return save(fig, path)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(
        prog="python -m riemann.follow", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--task", default="mug_on_rack")
    ap.add_argument("--stage", help="default: the task's first stage")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--seed", type=int, default=100000)
    ap.add_argument("--radius", type=float, default=0.08, help="metres")
    ap.add_argument("--turn", type=float, default=60.0, help="degrees")
    ap.add_argument("--results", type=Path, default=Path("results"))
    args = ap.parse_args(argv)
    result = follow(
        args.checkpoint, args.task, args.stage, args.frames, args.seed, args.radius, args.turn
    )
    write_json(args.results / "following" / f"{args.task}.json", result)
    png = figure(result, args.results / "figures" / f"following_{args.task}.png")
    r = result
    print(
        f"{args.task}/{r['stage']}: {r['fps_policy']:.1f} FPS for the policy (predict median "
        f"{r['predict_s_median']:.3f} s; render {r['observe_s_median']:.3f} s apart), tracking "
        f"D_geo mean {r['geodesic_mean']:.3f}, median {r['geodesic_median']:.3f}, max "
        f"{r['geodesic_max']:.3f}; figure {png}"
    )
    return result


if __name__ == "__main__":
    main()
