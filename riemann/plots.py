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
) -> Path:
    """One panel per ``(xyz, rgb, true_pose, predicted_pose, title)``; solid = true,
    dashed = predicted; each panel is centred on the true target, ``zoom`` metres wide."""
    fig = plt.figure(figsize=(4 * len(scenes), 4))
    for k, (xyz, rgb, true, pred, title) in enumerate(scenes):
        ax = fig.add_subplot(1, len(scenes), k + 1, projection="3d")
        centre = true[:3, 3]
        near = np.all(np.abs(xyz - centre) < zoom, axis=1)
        ax.scatter(*xyz[near].T, c=np.clip(rgb[near], 0, 1), s=4, depthshade=False)
        draw_frame(ax, true, zoom / 3, "-")
        draw_frame(ax, pred, zoom / 3, "--")
        for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
            set_lim(c - zoom, c + zoom)
        ax.set_title(title, fontsize=9)
        ax.set_axis_off()
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
