"""Scene clouds from files and calibrated RGB-D cameras (riemann.data.clouds): round trips
within 1 mm, colourless files, and clear errors for bad input."""

from __future__ import annotations

import json

import numpy as np
import open3d as o3d
import pytest

from riemann.data.clouds import RGBDFrame, fuse_rgbd, read_capture, read_cloud, write_cloud

K = np.array([[500.0, 0.0, 160.0], [0.0, 500.0, 120.0], [0.0, 0.0, 1.0]])
CENTRE, RADIUS = np.array([0.1, -0.05, 0.6]), 0.12


def _cloud(n=500, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.5, 0.5, (n, 3)), rng.uniform(0, 1, (n, 3)).astype(np.float32)


@pytest.mark.parametrize("suffix", [".npz", ".ply", ".pcd"])
def test_a_cloud_comes_back_from_its_file(tmp_path, suffix):
    xyz, rgb = _cloud()
    path = write_cloud(tmp_path / f"scene{suffix}", xyz, rgb)
    back_xyz, back_rgb = read_cloud(path)
    assert np.abs(back_xyz - xyz).max() < 1e-3
    assert np.abs(back_rgb - rgb).max() < 1 / 255 + 1e-6  # PLY/PCD may store 8-bit colours


def test_a_ply_without_colours_reads_as_grey_with_a_warning(tmp_path):
    xyz, _ = _cloud()
    o3d.io.write_point_cloud(
        str(tmp_path / "bare.ply"), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    )
    with pytest.warns(UserWarning, match="no colours; every point gets grey 0.5"):
        _, rgb = read_cloud(tmp_path / "bare.ply")
    assert np.all(rgb == 0.5)


def _look_at(eye: np.ndarray) -> np.ndarray:
    """Camera-to-world pose of an OpenCV camera at ``eye`` looking at the sphere's centre."""
    z = (CENTRE - eye) / np.linalg.norm(CENTRE - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], 1)
    T[:3, 3] = eye
    return T


def _sphere_depth(T: np.ndarray) -> np.ndarray:
    """Ray-cast depth (metres along the optical axis) of the sphere: an independent render."""
    v, u = np.indices((240, 320), dtype=np.float64)
    rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(K).T  # z = 1 per ray
    d = rays @ T[:3, :3].T
    oc = T[:3, 3] - CENTRE
    a, b, c = (d * d).sum(-1), 2 * (d @ oc), oc @ oc - RADIUS**2
    disc = b * b - 4 * a * c
    s = (-b - np.sqrt(np.clip(disc, 0, None))) / (2 * a)
    return np.where(disc > 0, s, 0.0)


def test_an_rgbd_rig_fuses_to_the_surface_it_saw(tmp_path):
    frames = []
    for i, eye in enumerate(
        [np.array([0.6, 0.0, 0.9]), np.array([-0.4, 0.5, 0.8]), np.array([0.0, -0.6, 0.5])]
    ):
        T = _look_at(eye)
        depth_mm = np.round(_sphere_depth(T) * 1000).astype(np.uint16)
        o3d.io.write_image(str(tmp_path / f"d{i}.png"), o3d.geometry.Image(depth_mm))
        color = np.full((240, 320, 3), 40 * (i + 1), np.uint8)
        o3d.io.write_image(str(tmp_path / f"c{i}.png"), o3d.geometry.Image(color))
        frames.append(
            {
                "depth": f"d{i}.png",
                "color": f"c{i}.png",
                "intrinsics": K.tolist(),
                "extrinsics": T.tolist(),
                "depth_scale": 1000.0,
            }
        )
    (tmp_path / "capture.json").write_text(json.dumps({"frames": frames}))
    xyz, rgb = read_cloud(tmp_path / "capture.json")
    distance = np.linalg.norm(xyz - CENTRE, axis=1)
    assert len(xyz) > 3000 and np.abs(distance - RADIUS).max() < 1e-3, "every point on the sphere"
    assert set(np.round(rgb[:, 0] * 255).astype(int)) == {40, 80, 120}, "each camera's colours"
    # The three views together see both sides of the sphere.
    assert (xyz[:, 0] - CENTRE[0]).min() < -0.08 and (xyz[:, 0] - CENTRE[0]).max() > 0.08


def test_invalid_depth_is_dropped():
    depth = np.array([[0.0, np.nan], [0.5, 20.0]])
    xyz, _ = fuse_rgbd([RGBDFrame(depth, K, np.eye(4), max_depth=3.0)])
    assert len(xyz) == 1 and np.isclose(xyz[0, 2], 0.5)


def test_bad_captures_get_clear_errors(tmp_path):
    np.save(tmp_path / "d.npy", np.ones((4, 4)))
    capture = tmp_path / "capture.json"
    capture.write_text(
        json.dumps({"frames": [{"depth": "d.npy", "extrinsics": np.eye(4).tolist()}]})
    )
    with pytest.raises(ValueError, match=r"capture.json: frame 0: missing 'intrinsics'"):
        read_capture(capture)
    shear = np.eye(4)
    shear[0, 1] = 0.3
    capture.write_text(
        json.dumps(
            {"frames": [{"depth": "d.npy", "intrinsics": K.tolist(), "extrinsics": shear.tolist()}]}
        )
    )
    with pytest.raises(ValueError, match="frame 0: extrinsics are not a rigid motion"):
        read_capture(capture)
    with pytest.raises(FileNotFoundError, match="nope.ply: no such file"):
        read_cloud(tmp_path / "nope.ply")
    (tmp_path / "x.xyz").write_text("1 2 3\n")
    with pytest.raises(ValueError, match="unknown cloud format '.xyz'"):
        read_cloud(tmp_path / "x.xyz")
