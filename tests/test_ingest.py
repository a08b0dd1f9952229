"""Real data in, poses out: a folder of recordings becomes a demo folder with one command,
and ``python -m riemann.predict`` answers for a cloud file."""

from __future__ import annotations

import json

import numpy as np
import pytest

from riemann.data.clouds import read_cloud, write_cloud
from riemann.data.demo import list_demos, read_demo
from riemann.data.synthetic import synthetic_demo
from riemann.ingest import main as ingest
from riemann.policy.registration import held_template
from riemann.predict import main as predict

from .helpers import slipped_hold_scene

SHIPPED = "results/checkpoints/mug_on_rack/pick.ckpt"
PLACE = "results/checkpoints/mug_on_rack/place.ckpt"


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


def _ingest(recordings, out):
    return ingest(
        ["--recordings", str(recordings), "--task", "t", "--stage", "place", "--out", str(out)]
    )


def test_a_recording_of_the_hand_becomes_a_held_template(tmp_path):
    """A place recorded with the hand (``holds``, ``tcp_pose``, ``hand_mask.npy``) keeps
    it, so its policy learns how the demonstrations held the object."""
    recordings = _recordings(tmp_path / "rig", 2)
    for i, folder in enumerate(sorted(recordings.iterdir())):
        target = json.loads((folder / "target.json").read_text())
        tcp = np.eye(4)
        tcp[:3, 3] = [0.1 * i, 0.0, 0.3]
        target.update(holds="pick", tcp_pose=tcp.tolist())
        (folder / "target.json").write_text(json.dumps(target))
        np.save(folder / "hand_mask.npy", np.arange(512) < 40)
    demos = [read_demo(p) for p in _ingest(recordings, tmp_path / "data")]
    assert [d.meta["holds"] for d in demos] == ["pick", "pick"]
    assert demos[1].tcp_pose[0, 3] == pytest.approx(0.1)
    assert demos[0].hand_mask.sum() == 40 and len(demos[0].without_hand()) == 472
    assert held_template(demos, radius=0.5) is not None


@pytest.mark.parametrize(
    "mask, error",
    [
        (np.ones(7, dtype=bool), r"take_00: hand_mask must be a bool array of shape \(512,\)"),
        (np.zeros(512), r"take_00: hand_mask must be a bool array"),
    ],
)
def test_a_bad_hand_mask_is_named(tmp_path, mask, error):
    recordings = _recordings(tmp_path / "rig", 1)
    np.save(recordings / "take_00" / "hand_mask.npy", mask)
    with pytest.raises(ValueError, match=error):
        _ingest(recordings, tmp_path / "data")
    assert not (tmp_path / "data").exists()


def test_a_bad_tcp_pose_is_named(tmp_path):
    recordings = _recordings(tmp_path / "rig", 1)
    target_file = recordings / "take_00" / "target.json"
    target = json.loads(target_file.read_text())
    target_file.write_text(json.dumps({**target, "tcp_pose": (2 * np.eye(4)).tolist()}))
    with pytest.raises(ValueError, match=r"take_00: tcp_pose must be a rigid 4x4"):
        _ingest(recordings, tmp_path / "data")
    target_file.write_text(json.dumps({**target, "tcp_pose": [[1, 0], "x"]}))
    with pytest.raises(ValueError, match=r"take_00/target.json: expected .*tcp_pose"):
        _ingest(recordings, tmp_path / "data")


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


def _hand_files(tmp_path, policy):
    scene = slipped_hold_scene(policy.held_template.points)
    write_cloud(tmp_path / "scene.npz", scene["xyz"], scene["rgb"])
    (tmp_path / "tcp.json").write_text(json.dumps(scene["tcp_pose"].tolist()))
    np.save(tmp_path / "mask.npy", scene["hand_mask"])
    return scene


def test_predict_corrects_a_place_for_the_hand_files(tmp_path, capsys):
    """``--tcp-pose`` and ``--hand-mask`` give the place ``predict`` gives for the hand."""
    from riemann.policy import load_policy

    policy = load_policy(PLACE)
    scene = _hand_files(tmp_path, policy)
    args = ["--checkpoint", PLACE, "--cloud", str(tmp_path / "scene.npz")]
    out = predict(
        [*args, "--tcp-pose", str(tmp_path / "tcp.json")]
        + ["--hand-mask", str(tmp_path / "mask.npy")]
    )
    xyz, rgb = read_cloud(tmp_path / "scene.npz")
    expected = policy.predict(xyz, rgb, tcp_pose=scene["tcp_pose"], hand_mask=scene["hand_mask"])
    np.testing.assert_allclose(out["pose"], expected["pose"], atol=1e-9)
    assert out["in_hand"]["accepted"] and out["in_hand"]["fitness"] == expected["in_hand"].fitness


def test_predict_names_a_bad_hand_file(tmp_path, capsys):
    from riemann.policy import load_policy

    _hand_files(tmp_path, load_policy(PLACE))
    args = ["--checkpoint", PLACE, "--cloud", str(tmp_path / "scene.npz")]
    np.save(tmp_path / "short.npy", np.ones(7, dtype=bool))
    (tmp_path / "scaled.json").write_text(json.dumps((2 * np.eye(4)).tolist()))
    hand = ["--tcp-pose", str(tmp_path / "tcp.json"), "--hand-mask"]
    with pytest.raises(ValueError, match=r"short.npy: the hand mask of scene.npz must be a bool"):
        predict([*args, *hand, str(tmp_path / "short.npy")])
    with pytest.raises(ValueError, match=r"scaled.json: the hand's pose must be a rigid 4x4"):
        predict([*args, "--tcp-pose", str(tmp_path / "scaled.json")])
    with pytest.raises(SystemExit):
        predict([*args, "--hand-mask", str(tmp_path / "mask.npy")])
    assert "--hand-mask needs --tcp-pose" in capsys.readouterr().err
