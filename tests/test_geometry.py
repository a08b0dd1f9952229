"""SE(3) geometry against hand-computed values and scipy's Rotation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from riemann.geometry import (
    apply,
    compose,
    geodesic_distance,
    imgs,
    inverse,
    make_pose,
    random_pose,
    random_rotation,
    rigid_transform_error,
    rotation_about_z,
    so3_exp,
    so3_log,
)


def axis_angle(axis, angle, dtype=torch.float64):
    a = torch.tensor(axis, dtype=dtype)
    return so3_exp(a / a.norm() * angle)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize(
    "axis,angle",
    [
        ([0, 0, 1], math.pi / 2),
        ([1, 0, 0], 0.3),
        ([1, 1, 0], 2.0),
        ([1, 2, 3], 1e-5),
        ([0, 1, 0], math.pi - 1e-6),
        ([1, -1, 2], math.pi),
        ([0, 0, 1], 0.0),
    ],
)
def test_log_of_known_rotation(axis, angle, dtype):
    R = axis_angle(axis, angle, dtype)
    w = so3_log(R)
    tol = 1e-5 if dtype == torch.float32 else 1e-10
    assert w.norm().item() == pytest.approx(angle, abs=tol)
    if 1e-3 < angle < math.pi - 1e-3:  # the axis is defined (up to sign at pi)
        expected = torch.tensor(axis, dtype=dtype) / torch.tensor(axis, dtype=dtype).norm()
        assert torch.allclose(w / w.norm(), expected, atol=tol)
    assert torch.allclose(so3_exp(w), R, atol=10 * tol)


def test_log_exact_at_pi_about_known_axes():
    for axis in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]):
        R = axis_angle(axis, math.pi)
        w = so3_log(R)
        a = torch.tensor(axis, dtype=torch.float64)
        a = a / a.norm()
        assert w.norm().item() == pytest.approx(math.pi, abs=1e-12)
        assert torch.allclose(w.abs(), (a * math.pi).abs(), atol=1e-12)


def test_rotation_about_z_by_hand():
    R = rotation_about_z(math.pi / 2)
    assert torch.allclose(
        R @ torch.tensor([1.0, 0, 0], dtype=R.dtype),
        torch.tensor([0.0, 1, 0], dtype=R.dtype),
        atol=1e-15,
    )


def test_geodesic_distance_by_hand():
    T_a = np.eye(4)
    T_b = np.eye(4)
    T_b[:3, :3] = Rotation.from_euler("z", 0.3).as_matrix()
    T_b[:3, 3] = [0.03, 0.04, 0.0]
    # sqrt(0.3^2 + 0.05^2)
    assert geodesic_distance(T_a, T_b) == pytest.approx(math.sqrt(0.09 + 0.0025), abs=1e-12)
    assert geodesic_distance(T_a, T_a) == pytest.approx(0.0, abs=1e-12)
    assert isinstance(geodesic_distance(T_a, T_b), np.ndarray)
    assert isinstance(geodesic_distance(torch.eye(4), torch.eye(4)), torch.Tensor)


def test_geodesic_distance_against_scipy(generator):
    Ta, Tb = random_pose(50, generator=generator), random_pose(50, generator=generator)
    ours = geodesic_distance(Ta.numpy(), Tb.numpy())
    rel = Rotation.from_matrix(Ta[:, :3, :3].numpy()).inv() * Rotation.from_matrix(
        Tb[:, :3, :3].numpy()
    )
    angle = rel.magnitude()
    dt = np.linalg.norm(Tb[:, :3, 3].numpy() - Ta[:, :3, 3].numpy(), axis=1)
    np.testing.assert_allclose(ours, np.sqrt(angle**2 + dt**2), atol=1e-10)


def test_log_against_scipy_rotvec(generator):
    R = random_rotation(200, generator=generator)
    ref = Rotation.from_matrix(R.numpy()).as_rotvec()
    np.testing.assert_allclose(so3_log(R).numpy(), ref, atol=1e-10)


def test_compose_inverse_apply(generator):
    T = random_pose(10, generator=generator)
    eye = torch.eye(4, dtype=T.dtype).expand_as(T)
    assert torch.allclose(compose(T, inverse(T)), eye, atol=1e-12)
    p = torch.randn(10, 5, 3, generator=generator, dtype=T.dtype)
    assert torch.allclose(apply(inverse(T), apply(T, p)), p, atol=1e-12)
    assert torch.allclose(make_pose(T[:, :3, :3], T[:, :3, 3]), T)


def assert_proper(R, tol=1e-6):
    eye = torch.eye(3, dtype=R.dtype).expand_as(R)
    assert torch.isfinite(R).all()
    assert torch.allclose(R.transpose(-1, -2) @ R, eye, atol=tol)
    assert torch.allclose(torch.linalg.det(R), torch.ones(R.shape[:-2], dtype=R.dtype), atol=tol)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_imgs_gives_proper_rotations(generator, dtype):
    v = torch.randn(100, 3, 3, generator=generator, dtype=torch.float64).to(dtype)
    assert_proper(imgs(v))
    R = random_rotation(20, generator=generator).to(dtype)
    assert torch.allclose(imgs(R), R, atol=1e-5)  # a rotation is a fixed point


def test_imgs_degenerate_inputs():
    x = torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64)
    cases = [
        torch.zeros(3, 3, dtype=torch.float64),  # all zero
        torch.stack([x, 2 * x, -x], -1),  # parallel columns
        torch.stack([torch.zeros(3, dtype=torch.float64), x, x], -1),  # zero first column
        -torch.eye(3, dtype=torch.float64),  # det -1
        torch.diag(torch.tensor([1.0, 1.0, 0.0], dtype=torch.float64)),  # zero third
    ]
    R = imgs(torch.stack(cases))
    assert_proper(R, tol=1e-9)


def test_rigid_transform_error_names_the_problem():
    assert rigid_transform_error(np.eye(4)) is None
    bad = np.eye(4)
    bad[0, 0] = -1
    assert "det" in rigid_transform_error(bad)
    bad = np.eye(4)
    bad[0, 1] = 0.5
    assert "orthonormal" in rigid_transform_error(bad)
    assert "shape" in rigid_transform_error(np.eye(3))
