"""``python -m riemann.evaluate``: SE(3) geodesic error of a trained policy on demo files.

Each demonstration's expert pose is the ground truth for the scene it holds, so the mean
geodesic distance over a folder of held-out episodes measures the policy directly.
Writes per-episode results and the aggregate as JSON (atomically) when ``--out`` is given.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

import numpy as np
from tqdm import tqdm

from riemann.data.demo import list_demos, read_demo
from riemann.geometry import geodesic_distance
from riemann.model import RiEMannPolicy


def evaluate_demos(policy: RiEMannPolicy, directory: str | Path) -> dict:
    """Per-episode geodesic distance and translation error; means over the folder.

    The first episode's scene and poses are kept under ``"example"`` for figures.
    """
    episodes, example = [], None
    for path in tqdm(list_demos(directory), desc=f"evaluate {Path(directory).name}", leave=False):
        demo = read_demo(path)
        pred = policy.predict(demo.xyz, demo.rgb)["pose"]
        episodes.append({
            "file": path.name,
            "geodesic": float(geodesic_distance(demo.pose, pred)),
            "translation_error": float(np.linalg.norm(pred[:3, 3] - demo.pose[:3, 3])),
        })
        if example is None:
            example = (demo.xyz, demo.rgb, demo.pose, pred)
    d = np.array([e["geodesic"] for e in episodes])
    return {"directory": str(directory), "episodes": episodes, "example": example,
            "mean_geodesic": float(d.mean()), "median_geodesic": float(np.median(d))}


def write_json(path: str | Path, data: dict) -> None:
    """Write ``data`` as JSON atomically (temporary file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=2)
    os.chmod(tmp, 0o644)  # mkstemp makes it private; results are for everyone to read
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", required=True, help="a training checkpoint (.ckpt)")
    parser.add_argument("--demos", required=True, nargs="+", help="folders of demo files")
    parser.add_argument("--out", help="JSON file for the results")
    parser.add_argument("--figure", help="PNG: the first episode of each folder, frames drawn")
    args = parser.parse_args(argv)
    policy = RiEMannPolicy.load(args.checkpoint)
    results = {str(d): evaluate_demos(policy, d) for d in args.demos}
    for d, r in results.items():
        print(f"{d}: mean geodesic {r['mean_geodesic']:.4f} over {len(r['episodes'])} episodes")
    if args.figure:
        figure_of(results, args.figure)
    if args.out:
        write_json(args.out, {d: {k: v for k, v in r.items() if k != "example"}
                              for d, r in results.items()})
    return results


def figure_of(results: dict, path: str | Path) -> Path:
    """True (solid) and predicted (dashed) frames on each folder's first episode."""
    from riemann.plots import plot_predictions

    scenes = [(*r["example"], f"{Path(d).name}: D_geo {r['episodes'][0]['geodesic']:.3f}")
              for d, r in results.items()]
    return plot_predictions(scenes, path)


if __name__ == "__main__":
    main()
