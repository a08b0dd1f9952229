"""The demonstration format: round trip, atomic writes, and errors that name the field."""

from __future__ import annotations

import json

import numpy as np
import pytest

from riemann.data.demo import Demo, DemoFormatError, list_demos, read_demo, write_demo


def make_demo(n=50, direction=None) -> Demo:
    rng = np.random.default_rng(0)
    pose = np.eye(4)
    pose[:3, 3] = [0.1, 0.2, 0.3]
    return Demo(
        xyz=rng.normal(size=(n, 3)).astype(np.float32),
        rgb=rng.uniform(size=(n, 3)).astype(np.float32),
        pose=pose,
        direction=direction,
        meta={"task": "t", "stage": "s", "setting": "T", "seed": 3},
    )


def test_round_trip(tmp_path):
    demo = make_demo(direction=np.array([0.0, 0.6, 0.8]))
    path = write_demo(tmp_path / "a" / "episode_000003.npz", demo)
    back = read_demo(path)
    np.testing.assert_array_equal(back.xyz, demo.xyz)
    np.testing.assert_array_equal(back.rgb, demo.rgb)
    np.testing.assert_array_equal(back.pose, demo.pose)
    np.testing.assert_array_equal(back.direction, demo.direction)
    assert back.meta == demo.meta
    assert back.xyz.dtype == np.float32 and back.pose.dtype == np.float64
    # Readable without the framework, and no temporary files left behind.
    with np.load(path) as z:
        assert json.loads(str(z["meta"]))["seed"] == 3
    assert [p.name for p in path.parent.iterdir()] == [path.name]
    assert list_demos(path.parent) == [path]


def test_round_trip_without_direction(tmp_path):
    back = read_demo(write_demo(tmp_path / "b.npz", make_demo()))
    assert back.direction is None and back.target_mask is None


def test_round_trip_of_the_masks_and_the_hand_pose(tmp_path):
    demo = make_demo()
    demo.target_mask = np.arange(50) % 3 == 0
    demo.hand_mask = np.arange(50) >= 45
    demo.tcp_pose = np.eye(4)
    demo.tcp_pose[:3, 3] = [0.1, -0.2, 0.4]
    back = read_demo(write_demo(tmp_path / "m.npz", demo))
    np.testing.assert_array_equal(back.target_mask, demo.target_mask)
    np.testing.assert_array_equal(back.hand_mask, demo.hand_mask)
    np.testing.assert_array_equal(back.tcp_pose, demo.tcp_pose)
    np.testing.assert_array_equal(back.without_hand(), demo.xyz[:45])


def rewrite(tmp_path, **changes):
    """A demo file with some arrays replaced or (value None) removed, written by hand."""
    demo = make_demo()
    arrays = {
        "xyz": demo.xyz,
        "rgb": demo.rgb,
        "pose": demo.pose,
        "meta": np.array(json.dumps(demo.meta)),
    }
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(
    "changes,field",
    [
        ({"pose": None}, "pose"),
        ({"meta": None}, "meta"),
        ({"xyz": np.zeros((50, 2), np.float32)}, "xyz"),
        ({"xyz": np.zeros((50, 3), np.int64)}, "xyz"),
        ({"rgb": np.full((50, 3), 2.0, np.float32)}, "rgb"),
        ({"rgb": np.zeros((49, 3), np.float32)}, "rgb"),
        ({"pose": np.diag([1.0, 1.0, -1.0, 1.0])}, "pose"),
        ({"pose": np.eye(3)}, "pose"),
        ({"meta": np.array(3)}, "meta"),
        ({"direction": np.array([1.0, 1.0, 0.0])}, "direction"),
        ({"target_mask": np.ones(49, bool)}, "target_mask"),
        ({"target_mask": np.ones(50, np.float32)}, "target_mask"),
        ({"hand_mask": np.ones(51, bool)}, "hand_mask"),
        ({"tcp_pose": np.diag([2.0, 1.0, 1.0, 1.0])}, "tcp_pose"),
    ],
)
def test_bad_files_name_file_and_field(tmp_path, changes, field):
    path = rewrite(tmp_path, **changes)
    with pytest.raises(DemoFormatError) as e:
        read_demo(path)
    assert str(path) in str(e.value) and field in str(e.value)


def test_nan_coordinates_rejected(tmp_path):
    xyz = make_demo().xyz.copy()
    xyz[3, 1] = np.nan
    with pytest.raises(DemoFormatError, match="xyz contains NaN"):
        read_demo(rewrite(tmp_path, xyz=xyz))


def test_not_an_npz(tmp_path):
    path = tmp_path / "junk.npz"
    path.write_text("not a zip")
    with pytest.raises(DemoFormatError, match="junk.npz"):
        read_demo(path)


def test_failed_write_leaves_nothing(tmp_path):
    bad = make_demo()
    bad.pose = np.zeros((4, 4))
    with pytest.raises(DemoFormatError):
        write_demo(tmp_path / "x.npz", bad)
    assert list(tmp_path.iterdir()) == []


def test_empty_folder_is_an_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no demonstration files"):
        list_demos(tmp_path)


def test_a_truncated_demo_file_is_named_in_the_error(tmp_path):
    rng = np.random.default_rng(0)
    path = write_demo(
        tmp_path / "episode_000001.npz", Demo(rng.random((50, 3)), rng.random((50, 3)), np.eye(4))
    )
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # an interrupted copy
    with pytest.raises(DemoFormatError, match="episode_000001.npz: not a readable .npz"):
        read_demo(path)
