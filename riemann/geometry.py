"""SO(3) and SE(3) in torch: log map, geodesic distance, IMGS, random motions.

Conventions used everywhere in the project:

* A pose is a 4x4 homogeneous matrix ``T = [[R, t], [0, 1]]`` in metres.
* The columns of ``R`` are the gripper's axes in the world frame. Column 2 (z) is
  the **approach axis** (from the palm towards the fingertips), column 1 (y) is the
  **finger-closing axis** (the fingers slide along it), column 0 is ``y x z``. This is
  the frame of the Franka Panda hand.

Every function is batched over leading dimensions and works in float32 and float64.
"""

from __future__ import annotations

import numpy as np
import torch

APPROACH_AXIS = 2
CLOSING_AXIS = 1


def _as_tensor(x: np.ndarray | torch.Tensor) -> tuple[torch.Tensor, bool]:
    if isinstance(x, np.ndarray):
        return torch.from_numpy(x), True
    return x, False


def hat(w: torch.Tensor) -> torch.Tensor:
    """Skew-symmetric matrix of ``w``: (..., 3) -> (..., 3, 3), ``hat(w) @ v = w x v``."""
    zero = torch.zeros_like(w[..., 0])
    x, y, z = w.unbind(-1)
    rows = [
        torch.stack([zero, -z, y], -1),
        torch.stack([z, zero, -x], -1),
        torch.stack([-y, x, zero], -1),
    ]
    return torch.stack(rows, -2)


def vee(m: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`hat` applied to the antisymmetric part: (..., 3, 3) -> (..., 3)."""
    return 0.5 * torch.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1
    )


def so3_exp(w: torch.Tensor) -> torch.Tensor:
    """Rotation matrix of the axis-angle vector ``w``: (..., 3) -> (..., 3, 3) (Rodrigues)."""
    theta2 = (w * w).sum(-1, keepdim=True)[..., None]
    theta = theta2.clamp_min(1e-30).sqrt()
    small = theta2 < 1e-8
    a = torch.where(small, 1 - theta2 / 6, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24, (1 - torch.cos(theta)) / theta2.clamp_min(1e-30))
    k = hat(w)
    eye = torch.eye(3, dtype=w.dtype, device=w.device).expand_as(k)
    return eye + a * k + b * (k @ k)


def so3_log(R: torch.Tensor) -> torch.Tensor:
    """Axis-angle vector of a rotation: (..., 3, 3) -> (..., 3), angle in [0, pi].

    Exact near 0 (series for theta / sin theta) and near pi, where the antisymmetric
    part vanishes and the axis is read from the symmetric part instead.
    """
    s_vec = vee(R)  # sin(theta) * axis
    sin_t = s_vec.norm(dim=-1)
    cos_t = ((R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1)
    theta = torch.atan2(sin_t, cos_t)

    # theta <= pi/2: w = theta / sin(theta) * s_vec, with the series near 0.
    t2 = theta * theta
    scale = torch.where(t2 < 1e-6, 1 + t2 / 6 + 7 * t2 * t2 / 360, theta / sin_t.clamp_min(1e-30))
    w_small = scale[..., None] * s_vec

    # theta > pi/2: (R + R^T)/2 = cos I + (1 - cos) a a^T; take the best-conditioned column.
    sym = 0.5 * (R + R.transpose(-1, -2))
    eye = torch.eye(3, dtype=R.dtype, device=R.device)
    aat = (sym - cos_t[..., None, None] * eye) / (1 - cos_t).clamp_min(1e-12)[..., None, None]
    col = aat.diagonal(dim1=-2, dim2=-1).argmax(-1)
    axis = torch.take_along_dim(aat, col[..., None, None].expand(*col.shape, 3, 1), dim=-1)[..., 0]
    axis = axis / axis.norm(dim=-1, keepdim=True).clamp_min(1e-30)
    sign = torch.where((axis * s_vec).sum(-1) < 0, -1.0, 1.0).to(R.dtype)
    w_large = (sign * theta)[..., None] * axis

    return torch.where((cos_t < 0)[..., None], w_large, w_small)


def rotation_angle(R_a: torch.Tensor, R_b: torch.Tensor) -> torch.Tensor:
    """Angle (radians) of the relative rotation ``R_a^T R_b``: (..., 3, 3) x2 -> (...)."""
    return so3_log(R_a.transpose(-1, -2) @ R_b).norm(dim=-1)


def geodesic_distance(T_a, T_b):
    """SE(3) geodesic distance of paper section 5.2 between 4x4 poses.

    ``sqrt(||log(R_a^T R_b)||^2 + ||t_b - t_a||^2)`` (radians and metres). Takes numpy
    arrays or torch tensors of shape (..., 4, 4) and returns the same type, shape (...).
    """
    a, was_numpy = _as_tensor(T_a)
    b, _ = _as_tensor(T_b)
    a, b = torch.broadcast_tensors(a, b.to(a.dtype))
    rot = so3_log(a[..., :3, :3].transpose(-1, -2) @ b[..., :3, :3])
    d = ((rot * rot).sum(-1) + ((b[..., :3, 3] - a[..., :3, 3]) ** 2).sum(-1)).sqrt()
    return d.numpy() if was_numpy else d


def _normalise(v: torch.Tensor, eps: float) -> tuple[torch.Tensor, torch.Tensor]:
    n = v.norm(dim=-1, keepdim=True)
    ok = n > eps
    return torch.where(ok, v / n.clamp_min(eps), torch.zeros_like(v)), ok


def _any_orthogonal(u: torch.Tensor) -> torch.Tensor:
    """A unit vector orthogonal to the unit vector ``u``: cross with its least-aligned axis."""
    basis = torch.eye(3, dtype=u.dtype, device=u.device)
    pick = basis[u.abs().argmin(-1)]
    v = torch.linalg.cross(u, pick)
    return v / v.norm(dim=-1, keepdim=True)


def imgs(vectors: torch.Tensor, eps: float = 1e-9) -> torch.Tensor:
    """Iterative modified Gram-Schmidt (paper appendix A.2), then a proper rotation.

    ``vectors``: (..., 3, 3) whose columns are the three predicted axes. Two sweeps of
    modified Gram-Schmidt orthogonalise the columns; the first two are normalised and
    the third is replaced by their cross product, so ``det = +1`` always (a left-handed
    prediction keeps its first two axes). Degenerate input (a zero column, parallel
    columns) falls back to deterministic axes instead of producing NaN.
    """
    v = list(vectors.unbind(-1))
    for _ in range(2):
        for i in range(3):
            for j in range(i):
                denom = (v[j] * v[j]).sum(-1, keepdim=True)
                coef = (v[i] * v[j]).sum(-1, keepdim=True) / denom.clamp_min(eps * eps)
                v[i] = v[i] - torch.where(denom > eps * eps, coef, torch.zeros_like(coef)) * v[j]
    x, x_ok = _normalise(v[0], eps)
    ex = torch.zeros_like(x)
    ex[..., 0] = 1
    x = torch.where(x_ok, x, ex)
    y = v[1] - (v[1] * x).sum(-1, keepdim=True) * x
    y, y_ok = _normalise(y, eps)
    y = torch.where(y_ok, y, _any_orthogonal(x))
    z = torch.linalg.cross(x, y)
    return torch.stack([x, y, z], -1)


def random_rotation(
    n: int | None = None,
    *,
    generator: torch.Generator | None = None,
    dtype: torch.dtype = torch.float64,
) -> torch.Tensor:
    """Uniformly random rotations (Haar measure) from normalised Gaussian quaternions."""
    q = torch.randn((1 if n is None else n, 4), generator=generator, dtype=dtype)
    q = q / q.norm(dim=-1, keepdim=True)
    R = quaternion_to_matrix(q)
    return R[0] if n is None else R


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrix of unit quaternions ``(w, x, y, z)``: (..., 4) -> (..., 3, 3)."""
    w, x, y, z = q.unbind(-1)
    rows = [
        torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ]
    return torch.stack(rows, -2)


def rotation_about_z(angle: torch.Tensor | float) -> torch.Tensor:
    """Rotation matrices about the world z axis: (...) -> (..., 3, 3)."""
    a = torch.as_tensor(angle, dtype=torch.float64)
    c, s, o, z = torch.cos(a), torch.sin(a), torch.ones_like(a), torch.zeros_like(a)
    return torch.stack(
        [torch.stack([c, -s, z], -1), torch.stack([s, c, z], -1), torch.stack([z, z, o], -1)], -2
    )


def make_pose(R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """4x4 poses from rotations (..., 3, 3) and translations (..., 3)."""
    T = torch.zeros((*R.shape[:-2], 4, 4), dtype=R.dtype, device=R.device)
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1
    return T


def random_pose(
    n: int | None = None,
    *,
    translation_scale: float = 1.0,
    generator: torch.Generator | None = None,
    dtype: torch.dtype = torch.float64,
) -> torch.Tensor:
    """Random rigid motions: uniform rotation, Gaussian translation of the given scale."""
    R = random_rotation(n, generator=generator, dtype=dtype)
    t = translation_scale * torch.randn(R.shape[:-1], generator=generator, dtype=dtype)
    return make_pose(R, t)


def inverse(T: torch.Tensor) -> torch.Tensor:
    """Inverse of rigid transforms (..., 4, 4) without a general matrix inverse."""
    R_t = T[..., :3, :3].transpose(-1, -2)
    return make_pose(R_t, -(R_t @ T[..., :3, 3:4])[..., 0])


def compose(*transforms: torch.Tensor) -> torch.Tensor:
    """Product ``T_1 @ T_2 @ ...`` of rigid transforms (applied right to left)."""
    out = transforms[0]
    for T in transforms[1:]:
        out = out @ T
    return out


def apply(T: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Apply rigid transforms (..., 4, 4) to points (..., N, 3)."""
    return points @ T[..., :3, :3].transpose(-1, -2) + T[..., None, :3, 3]


def rigid_transform_error(T: np.ndarray) -> str | None:
    """Why ``T`` is not a rigid 4x4 transform, or None when it is one (tolerance 1e-4)."""
    T = np.asarray(T)
    if T.shape != (4, 4):
        return f"expected shape (4, 4), got {T.shape}"
    if not np.all(np.isfinite(T)):
        return "contains NaN or infinite values"
    if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-6):
        return f"last row must be [0, 0, 0, 1], got {T[3].tolist()}"
    R = T[:3, :3]
    ortho = float(np.abs(R.T @ R - np.eye(3)).max())
    if ortho > 1e-4:
        return f"rotation is not orthonormal (max |R^T R - I| = {ortho:.2e})"
    det = float(np.linalg.det(R))
    if abs(det - 1) > 1e-4:
        return f"rotation det is {det:.4f}, expected +1"
    return None


__all__ = [
    "APPROACH_AXIS",
    "CLOSING_AXIS",
    "apply",
    "compose",
    "geodesic_distance",
    "hat",
    "imgs",
    "inverse",
    "make_pose",
    "quaternion_to_matrix",
    "random_pose",
    "random_rotation",
    "rigid_transform_error",
    "rotation_about_z",
    "rotation_angle",
    "so3_exp",
    "so3_log",
    "vee",
]
