"""Wigner-D matrices of per-edge frames, factored so that no matrix exponential is needed.

e3nn's polar axis is y: a rotation about y acts on the real basis of degree ``l`` (index
``i = l + m``) as ``(D_y(a) x)_i = cos(m a) x_i - sin(m a) x_{2l-i}``, elementwise. The
frame of an edge with direction ``u = (sin b sin a, cos b, sin b cos a)`` is
``R = R_y(a) R_x(b)``, which maps the y-axis onto ``u``. A rotation about x is one about y
conjugated by the fixed quarter turn ``Q`` about z (``Q e_y = e_x``), so
``D_l(R) = D_y(a) J_l D_y(b) J_l^T`` with the constant ``J_l = D_l(Q)`` (the "J trick" of
Pinchon-Hoggan and EquiformerV2): two elementwise steps and one constant product per edge,
instead of e3nn's per-edge matrix exponentials (about 15x slower here, see design.md 8).
"""

from __future__ import annotations

from functools import cache

import torch
from e3nn import o3

# Quarter turn about z: maps the y-axis onto the x-axis, so Q R_y(b) Q^T = R_x(b).
_QUARTER_TURN = ((0.0, 1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, 1.0))


@cache
def _j_matrix64(l: int) -> torch.Tensor:
    """``D_l(Q)`` (2l+1, 2l+1) in float64, computed once per degree.

    e3nn builds its generators in the default dtype, so switch it to float64 meanwhile.
    """
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    try:
        return o3.Irrep(l, 1).D_from_matrix(torch.tensor(_QUARTER_TURN))
    finally:
        torch.set_default_dtype(previous)


def j_matrix(l: int, dtype: torch.dtype, device: torch.device | str) -> torch.Tensor:
    """The constant ``J_l`` (2l+1, 2l+1) in the requested dtype (exact in float64)."""
    return _j_matrix64(l).to(dtype=dtype, device=device)


def multiple_angles(cos: torch.Tensor, sin: torch.Tensor, lmax: int) -> torch.Tensor:
    """``(cos(m t), sin(m t))`` for m = 0..lmax from ``cos t``, ``sin t`` (E,) -> (2, E, lmax+1).

    By the angle-addition recursion (complex powers), so no trigonometric call is needed.
    """
    c = [torch.ones_like(cos), cos]
    s = [torch.zeros_like(sin), sin]
    for _ in range(2, lmax + 1):
        c.append(c[-1] * cos - s[-1] * sin)
        s.append(s[-1] * cos + c[-2] * sin)
    return torch.stack([torch.stack(c[: lmax + 1], -1), torch.stack(s[: lmax + 1], -1)])


def y_rotation_tables(
    cos_sin: torch.Tensor, l: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-index factors of ``D_y`` for degree l: ``(cos(m t), sin(m t))`` each (E, 2l+1)."""
    m = torch.arange(-l, l + 1, device=cos_sin.device)
    return cos_sin[0][:, m.abs()], cos_sin[1][:, m.abs()] * m.sign().to(cos_sin.dtype)


def edge_angles(vec: torch.Tensor, eps: float = 1e-12) -> tuple[torch.Tensor, ...]:
    """``(cos a, sin a, cos b, sin b)`` (E,) each, with ``vec / |vec| = angles_to_xyz(a, b)``.

    Along the y-axis ``a`` is arbitrary and taken as 0; the branch keeps gradients finite.
    """
    u = vec / vec.norm(dim=-1, keepdim=True).clamp_min(eps)
    x, y, z = u.unbind(-1)
    rho = torch.sqrt((x * x + z * z).clamp_min(eps * eps))
    polar = (x * x + z * z) <= eps * eps
    cos_a = torch.where(polar, torch.ones_like(x), z / rho)
    sin_a = torch.where(polar, torch.zeros_like(x), x / rho)
    return cos_a, sin_a, y.clamp(-1.0, 1.0), torch.where(polar, torch.zeros_like(rho), rho)


def edge_frame_wigner(vec: torch.Tensor, lmax: int) -> list[torch.Tensor]:
    """``D_l(R_e)`` for l = 0..lmax, each (E, 2l+1, 2l+1), where ``R_e e_y = vec_e / |vec_e|``.

    ``x_edge = D^T x`` expresses a feature in the edge's frame (edge along y);
    ``D y`` brings a result back. Built once per graph and shared by every layer.
    """
    cos_a, sin_a, cos_b, sin_b = edge_angles(vec)
    alpha = multiple_angles(cos_a, sin_a, lmax)
    beta = multiple_angles(cos_b, sin_b, lmax)
    out = []
    for l in range(lmax + 1):
        if l == 0:
            out.append(torch.ones(vec.shape[0], 1, 1, dtype=vec.dtype, device=vec.device))
            continue
        J = j_matrix(l, vec.dtype, vec.device)
        flip = torch.arange(2 * l, -1, -1, device=vec.device)
        # J D_y(b): column j is J[:, j] cos(m_j b) + J[:, 2l-j] sin(m_j b).
        cb, sb = y_rotation_tables(beta, l)
        jd = J[None] * cb[:, None, :] + J[:, flip][None] * sb[:, None, :]
        m = (jd.reshape(-1, 2 * l + 1) @ J.T).reshape(-1, 2 * l + 1, 2 * l + 1)
        # D_y(a) M: row i is cos(m_i a) M[i] - sin(m_i a) M[2l-i].
        ca, sa = y_rotation_tables(alpha, l)
        out.append(ca[:, :, None] * m - sa[:, :, None] * m[:, flip, :])
    return out
