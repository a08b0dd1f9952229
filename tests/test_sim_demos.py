"""The demonstration CLI writes every stage in the shared format."""

from __future__ import annotations

import numpy as np

from riemann.data.demo import demo_dir, demo_filename, read_demo
from riemann.demos import main


def test_cli_writes_readable_demos_for_every_stage(tmp_path, capsys):
    main(
        [
            "--task",
            "mug_on_rack",
            "--setting",
            "T",
            "--episodes",
            "1",
            "--seed",
            "3",
            "--out",
            str(tmp_path),
        ]
    )
    pick = read_demo(demo_dir(tmp_path, "mug_on_rack", "pick", "T") / demo_filename(3))
    place = read_demo(demo_dir(tmp_path, "mug_on_rack", "place", "T") / demo_filename(3))
    assert pick.xyz.shape == (8192, 3) and pick.direction is None
    assert pick.meta["task"] == "mug_on_rack" and pick.meta["seed"] == 3
    assert pick.meta["stage"] == "pick" and place.meta["stage"] == "place"
    assert "receiver_pose" in place.meta and "instance_params" in place.meta
    assert not np.array_equal(pick.xyz, place.xyz)  # the place scene shows the mug in hand
    # The renderer's segmentation of the mug: about a seventh of the scene's points.
    assert 500 < pick.target_mask.sum() < 2500 and 500 < place.target_mask.sum() < 2500
    mug = pick.xyz[pick.target_mask]
    assert np.ptp(mug, axis=0).max() < 0.25  # one object, not points strewn over the table
    # The place starts with the mug in the hand: the hand's points lie around its TCP.
    assert place.meta["holds"] == "pick" and "holds" not in pick.meta
    hand = place.xyz[place.hand_mask] - place.tcp_pose[:3, 3]
    assert place.hand_mask.sum() > 100 and np.linalg.norm(hand, axis=1).max() < 0.2
    assert "wrote 2 demonstration files" in capsys.readouterr().out


def test_cli_reports_a_bad_mesh_file_without_a_traceback(tmp_path, capsys):
    code = main(
        [
            "--task",
            "mug_on_rack",
            "--episodes",
            "1",
            "--out",
            str(tmp_path),
            "--mesh",
            str(tmp_path / "missing.obj"),
        ]
    )
    assert code == 2 and "no such mesh file" in capsys.readouterr().err


def test_cached_demos_are_kept_unless_the_task_changed_since(tmp_path, monkeypatch):
    from riemann.sim.recording import generate
    from riemann.sim.tasks import TASK_CLASSES

    assert generate("mug_on_rack", "T", 1, 3, tmp_path, skip_existing=True) == (2, [])
    pick = demo_dir(tmp_path, "mug_on_rack", "pick", "T") / demo_filename(3)
    assert read_demo(pick).meta["task_version"] == TASK_CLASSES["mug_on_rack"].version
    assert generate("mug_on_rack", "T", 1, 3, tmp_path, skip_existing=True) == (0, [])
    # A change that moves the expert's targets bumps the version: the cache is made again.
    monkeypatch.setattr(TASK_CLASSES["mug_on_rack"], "version", 7)
    assert generate("mug_on_rack", "T", 1, 3, tmp_path, skip_existing=True) == (2, [])
    assert read_demo(pick).meta["task_version"] == 7
    pick.write_bytes(pick.read_bytes()[:1000])  # truncated by an interrupted run
    assert generate("mug_on_rack", "T", 1, 3, tmp_path, skip_existing=True) == (2, [])
