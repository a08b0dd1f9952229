"""Figures: a scene cloud with the true and predicted gripper frames drawn as axes."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from riemann.geometry import geodesic_distance  # noqa: E402

AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")


def draw_frame(ax, pose: np.ndarray, length: float, style: str) -> None:
    """Draw a pose's x, y, z axes (red, green, blue) from its origin."""
    for i, color in enumerate(AXIS_COLORS):
        end = pose[:3, 3] + length * pose[:3, i]
        ax.plot(*np.stack([pose[:3, 3], end]).T, color=color, linestyle=style, linewidth=2)


def save(fig, path: str | Path, dpi: int = 110) -> Path:
    """Lay out, write (the folder made if needed) and close a figure."""
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def draw_close_up(ax, xyz, rgb, true: np.ndarray, pred: np.ndarray, zoom: float) -> None:
    """The points within ``zoom`` of the true target in their colours, the true (solid)
    and predicted (dashed) frames, axes limited to the same cube."""
    centre = true[:3, 3]
    near = np.all(np.abs(xyz - centre) < zoom, axis=1)
    ax.scatter(*xyz[near].T, c=np.clip(rgb[near], 0, 1), s=4, depthshade=False)
    draw_frame(ax, true, zoom / 3, "-")
    draw_frame(ax, pred, zoom / 3, "--")
    for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        set_lim(c - zoom, c + zoom)
    ax.set_axis_off()


def plot_predictions(
    scenes: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, str]],
    path: str | Path,
    zoom: float = 0.15,
    errors: Sequence[Sequence[float]] | None = None,
) -> Path:
    """One panel per ``(xyz, rgb, true_pose, predicted_pose, title)``; solid = true,
    dashed = predicted; each panel is centred on the true target, ``zoom`` metres wide.
    With ``errors`` (per scene, every episode's geodesic distance), a bar chart of them
    below each panel: one example hides how the others went."""
    rows = 1 if errors is None else 2
    fig = plt.figure(figsize=(4 * len(scenes), 4 * rows))
    for k, (xyz, rgb, true, pred, title) in enumerate(scenes):
        ax = fig.add_subplot(rows, len(scenes), k + 1, projection="3d")
        draw_close_up(ax, xyz, rgb, true, pred, zoom)
        ax.set_title(title, fontsize=9)
        if errors is not None:
            bars = fig.add_subplot(rows, len(scenes), len(scenes) + k + 1)
            bars.bar(np.arange(len(errors[k])), errors[k], color="tab:gray")
            bars.set_xlabel("episode")
            bars.set_ylabel("geodesic distance")
            bars.set_title(
                f"mean {np.mean(errors[k]):.3f}, median {np.median(errors[k]):.3f}", fontsize=9
            )
    return save(fig, path)


def plot_saliency(
    policy,
    xyz: np.ndarray,
    rgb: np.ndarray,
    expert_pose: np.ndarray,
    title: str,
    path: str | Path,
    zoom: float = 0.15,
) -> Path:
    """What a policy saw and did on one scene: left, the whole pre-processed cloud coloured
    by phi's saliency weights; right, the points within ``zoom`` of the expert's target in
    their own colours, with the expert's (solid) and the predicted (dashed) gripper frames.
    ``policy``: any :class:`riemann.policy.ScenePolicy` (the baseline's map lies over its
    first level's centres)."""
    pts, col = policy.preprocess(xyz, rgb)
    param = next(policy.parameters())
    with torch.no_grad():
        out = policy(
            [torch.as_tensor(pts, dtype=param.dtype)], [torch.as_tensor(col, dtype=param.dtype)]
        )
    weights = torch.softmax(out.saliency_logits, 0).double().numpy()
    on = out.points.xyz.double().numpy()  # the points the map lies over
    pred = out.pose[0].double().numpy()
    fig = plt.figure(figsize=(11, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    order = np.argsort(weights)  # the salient points drawn last, on top
    sc = ax.scatter(*on[order].T, c=weights[order], cmap="viridis", s=2, depthshade=False)
    fig.colorbar(sc, ax=ax, shrink=0.6, label="saliency weight")
    ax.set_box_aspect(np.maximum(np.ptp(pts, axis=0), 1e-3))
    ax.set_title(f"{title}\nsaliency over {len(on)} points", fontsize=9)
    ax = fig.add_subplot(1, 2, 2, projection="3d")
    draw_close_up(ax, pts, col, expert_pose, pred, zoom)
    d = float(geodesic_distance(expert_pose, pred))
    ax.set_title(f"expert (solid) and predicted (dashed) frames, D_geo {d:.3f}", fontsize=9)
    return save(fig, path)
