"""A trained policy scored offline, on demonstration files: no simulator.

Each demonstration's expert pose is the ground truth for the scene it holds, so the mean
geodesic distance over a folder of held-out episodes measures the policy directly, and
:func:`stage_errors` says which network an error comes from. Used by ``riemann evaluate
--demos``, by training's held-out summary (:class:`riemann.training.callbacks.HeldOutSummary`)
and by the synthetic sweeps.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from riemann.data.demo import Demo, list_demos, read_demo
from riemann.geometry import geodesic_distance, rotation_angle
from riemann.policy import ScenePolicy, TeacherForcing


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


def figure_of(results: dict, path: str | Path) -> Path:
    """True (solid) and predicted (dashed) frames on each folder's first episode, and
    every episode's geodesic distance."""
    from riemann.evaluation.plots import plot_predictions

    scenes = [
        (*r["example"], f"{Path(d).name}: D_geo {r['episodes'][0]['geodesic']:.3f}")
        for d, r in results.items()
    ]
    errors = [[e["geodesic"] for e in r["episodes"]] for r in results.values()]
    return plot_predictions(scenes, path, errors=errors)
