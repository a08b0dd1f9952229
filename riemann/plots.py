"""Figures: a scene cloud with the true and predicted gripper frames drawn as axes."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")


def draw_frame(ax, pose: np.ndarray, length: float, style: str) -> None:
    """Draw a pose's x, y, z axes (red, green, blue) from its origin."""
    for i, color in enumerate(AXIS_COLORS):
        end = pose[:3, 3] + length * pose[:3, i]
        ax.plot(*np.stack([pose[:3, 3], end]).T, color=color, linestyle=style, linewidth=2)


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
        centre = true[:3, 3]
        near = np.all(np.abs(xyz - centre) < zoom, axis=1)
        ax.scatter(*xyz[near].T, c=np.clip(rgb[near], 0, 1), s=4, depthshade=False)
        draw_frame(ax, true, zoom / 3, "-")
        draw_frame(ax, pred, zoom / 3, "--")
        for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
            set_lim(c - zoom, c + zoom)
        ax.set_title(title, fontsize=9)
        ax.set_axis_off()
        if errors is not None:
            bars = fig.add_subplot(rows, len(scenes), len(scenes) + k + 1)
            bars.bar(np.arange(len(errors[k])), errors[k], color="tab:gray")
            bars.set_xlabel("episode")
            bars.set_ylabel("geodesic distance")
            bars.set_title(f"mean {np.mean(errors[k]):.3f}, median {np.median(errors[k]):.3f}",
                           fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
