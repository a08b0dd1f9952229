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


# The Panda hand in its TCP frame (riemann.sim.robot): fingertips 4 cm either side of the
# TCP along the closing axis (y), 5 cm long, the palm, then the flange 10.34 cm back.
GRIPPER_OUTLINE = np.array(
    [[0, -0.04, 0], [0, -0.04, -0.05], [0, 0.04, -0.05], [0, 0.04, 0],
     [0, 0.04, -0.05], [0, 0, -0.05], [0, 0, -0.1034]]
)  # fmt: skip


def draw_gripper(ax, pose: np.ndarray, color: str, style: str, label: str) -> None:
    """The hand's outline at ``pose`` (a TCP frame), as a robot would stand there."""
    line = GRIPPER_OUTLINE @ pose[:3, :3].T + pose[:3, 3]
    ax.plot(*line.T, color=color, linestyle=style, linewidth=2.5, label=label)


def plot_stage(
    policy,
    xyz: np.ndarray,
    rgb: np.ndarray,
    expert_pose: np.ndarray,
    predicted_pose: np.ndarray,
    title: str,
    path: str | Path,
    top: int = 12,
    zoom: float = 0.15,
) -> Path:
    """What a policy saw and did in one stage: the scene as the cameras saw it, with the
    expert's (solid, black) and the predicted (dashed, orange) hand and phi's ``top``
    strongest points (magenta); right, the same within ``zoom`` of the expert's target.
    ``predicted_pose`` is the action taken (after any turns, modes and registration);
    phi's points are its one reading of the scene. ``policy``: any
    :class:`riemann.policy.ScenePolicy` (the baseline's map lies over its first level's
    centres)."""
    pts, col = policy.preprocess(xyz, rgb)
    param = next(policy.parameters())
    with torch.no_grad():
        out = policy(
            [torch.as_tensor(pts, dtype=param.dtype)], [torch.as_tensor(col, dtype=param.dtype)]
        )
    on = out.points.xyz.double().numpy()
    strongest = on[np.argsort(out.saliency_logits.double().numpy())[-top:]]
    d = float(geodesic_distance(expert_pose, predicted_pose))
    centre = expert_pose[:3, 3]
    fig = plt.figure(figsize=(13, 6))
    for k, (near, name) in enumerate(((None, title), (zoom, f"within {zoom:.2f} m of the target"))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        keep = np.ones(len(xyz), bool) if near is None else np.all(np.abs(xyz - centre) < near, 1)
        ax.scatter(*xyz[keep].T, c=np.clip(rgb[keep], 0, 1), s=1 if near is None else 5,
                   linewidths=0, depthshade=False)  # fmt: skip
        shown = (
            strongest if near is None else strongest[np.all(np.abs(strongest - centre) < near, 1)]
        )
        ax.scatter(*shown.T, c="magenta", s=40, marker="o", edgecolors="k", depthshade=False,
                   label=f"phi's {top} strongest points")  # fmt: skip
        draw_gripper(ax, expert_pose, "k", "-", "expert")
        draw_gripper(ax, predicted_pose, "tab:orange", "--", f"predicted (D_geo {d:.3f})")
        ax.view_init(38, -70)  # from in front of the table, above, as the cameras are
        if near is None:
            ax.set_box_aspect(np.maximum(np.ptp(xyz, axis=0), 1e-3))
        else:
            for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
                set_lim(c - near, c + near)
            ax.legend(loc="upper left", fontsize=8)
        ax.set_axis_off()
        ax.set_title(name, fontsize=10)
    return save(fig, path)
