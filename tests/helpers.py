"""Small test utilities shared across test modules."""

from __future__ import annotations

import contextlib

import numpy as np
import torch


@contextlib.contextmanager
def float64_default():
    """Build modules in float64, so that constants they bake in are float64 too."""
    old = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    try:
        yield
    finally:
        torch.set_default_dtype(old)


def slipped_hold_scene(held_points: np.ndarray) -> dict:
    """A place's scene whose object (``held_points``, a held template's) turned 10 degrees
    in the hand against the demos' hold: ``xyz``, ``rgb``, the hand's ``tcp_pose`` and
    ``hand_mask`` (its fingers' points, first)."""
    rng = np.random.default_rng(0)
    tcp = np.eye(4)
    tcp[:3, 3] = [0.2, 0.1, 0.35]
    slip = np.eye(4)
    slip[:2, :2] = [[np.cos(0.17), -np.sin(0.17)], [np.sin(0.17), np.cos(0.17)]]
    held = held_points @ (tcp @ slip)[:3, :3].T + (tcp @ slip)[:3, 3]
    table = np.c_[rng.uniform(-0.4, 0.4, (1500, 2)), np.zeros(1500)]
    fingers = tcp[:3, 3] + 0.01 * rng.normal(size=(50, 3))
    xyz = np.concatenate([fingers, held, table])
    mask = np.arange(len(xyz)) < len(fingers)
    return {"xyz": xyz, "rgb": rng.random(xyz.shape), "tcp_pose": tcp, "hand_mask": mask}
