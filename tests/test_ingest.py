"""Real data in, poses out: a folder of recordings becomes a demo folder with one command,
and ``python -m riemann.predict`` answers for a cloud file."""

from __future__ import annotations

import json

import numpy as np
import pytest

from riemann.data.clouds import write_cloud
from riemann.data.demo import list_demos, read_demo
from riemann.data.synthetic import synthetic_demo
from riemann.ingest import main as ingest
from riemann.predict import main as predict

SHIPPED = "results/checkpoints/mug_on_rack/pick.ckpt"


def _recordings(root, n=3):
    for i in range(n):
        demo = synthetic_demo(seed=i, num_points=512)
        folder = root / f"take_{i:02d}"
        folder.mkdir(parents=True)
        write_cloud(folder / ("cloud.ply" if i % 2 else "cloud.npz"), demo.xyz, demo.rgb)
        (folder / "target.json").write_text(json.dumps({"pose": demo.pose.tolist()}))
    return root


def test_a_folder_of_recordings_becomes_demos(tmp_path):
    recordings = _recordings(tmp_path / "rig")
    paths = ingest(
        [
            "--recordings",
            str(recordings),
            "--task",
            "my_task",
            "--stage",
            "pick",
            "--out",
            str(tmp_path / "data"),
        ]
    )
    files = list_demos(tmp_path / "data" / "my_task" / "pick" / "T")
    assert [p.name for p in paths] == [f.name for f in files] and len(files) == 3
    demo = read_demo(files[1])
    original = synthetic_demo(seed=1, num_points=512)
    assert np.allclose(demo.pose, original.pose) and np.abs(demo.xyz - original.xyz).max() < 1e-3
    assert demo.meta["source"].endswith("take_01")


def test_a_recording_without_its_target_is_named(tmp_path):
    recordings = _recordings(tmp_path / "rig", 1)
    (recordings / "take_00" / "target.json").unlink()
    with pytest.raises(FileNotFoundError, match=r"take_00/target.json: no such file"):
        ingest(
            [
                "--recordings",
                str(recordings),
                "--task",
                "t",
                "--stage",
                "pick",
                "--out",
                str(tmp_path),
            ]
        )


def test_predict_answers_for_a_ply_file(tmp_path, capsys):
    demo = synthetic_demo(seed=0, num_points=4096)
    write_cloud(tmp_path / "scene.ply", demo.xyz, demo.rgb)
    out = predict(
        [
            "--checkpoint",
            SHIPPED,
            "--cloud",
            str(tmp_path / "scene.ply"),
            "--out",
            str(tmp_path / "pose.json"),
        ]
    )
    written = json.loads((tmp_path / "pose.json").read_text())
    assert written == json.loads(capsys.readouterr().out) == out
    pose = np.asarray(out["pose"])
    assert pose.shape == (4, 4) and np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-5)
    assert len(out["saliency_point"]) == 3 and out["direction"] is None and out["seconds"] > 0
