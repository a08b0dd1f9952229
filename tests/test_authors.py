"""The authors' demo format (HeegerGao/RiEMann) to ours and back."""

from __future__ import annotations

import numpy as np
import pytest

from riemann.data.authors import read_authors, write_authors
from riemann.geometry import random_rotation


def _authors_file(path, trajectories=2, frames=3, n=64):
    rng = np.random.default_rng(0)
    R = random_rotation(trajectories * frames).numpy().reshape(trajectories, frames, 3, 3)
    arrays = {
        "xyz": rng.uniform(-1, 1, (trajectories, frames, n, 3)),
        "rgb": rng.uniform(0, 1, (trajectories, frames, n, 3)),
        "seg_center": rng.uniform(-1, 1, (trajectories, frames, 3)),
        # v1, v2, v3 in a row are the rotation's columns (their train_mani.py transposes).
        "axes": np.swapaxes(R, -1, -2).reshape(trajectories, frames, 9),
    }
    np.savez(path, **arrays)
    return arrays, R


def test_their_demos_become_ours_and_come_back(tmp_path):
    arrays, R = _authors_file(tmp_path / "demo.npz")
    demos = read_authors(tmp_path / "demo.npz", "mug_on_rack", "pick")
    assert len(demos) == 6
    d = demos[4]  # trajectory 1, frame 1
    assert (d.meta["trajectory"], d.meta["frame"]) == (1, 1)
    assert np.allclose(d.pose[:3, :3], R[1, 1]) and np.allclose(
        d.pose[:3, 0], arrays["axes"][1, 1, :3]
    )
    assert np.allclose(d.pose[:3, 3], arrays["seg_center"][1, 1])
    write_authors(tmp_path / "back.npz", demos)
    with np.load(tmp_path / "back.npz") as back:
        for key, value in arrays.items():
            assert np.allclose(back[key], value, atol=1e-6), key


def test_a_file_in_another_layout_is_named(tmp_path):
    np.savez(tmp_path / "bad.npz", xyz=np.zeros((5, 3)), rgb=np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"bad.npz: missing \['seg_center', 'axes'\]"):
        read_authors(tmp_path / "bad.npz", "mug_on_rack", "pick")
