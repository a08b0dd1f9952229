"""Wigner-D matrices of per-edge frames, factored so that no matrix exponential is needed.

e3nn's polar axis is y: a rotation about y acts on the real basis of degree ``l`` (index
``i = l + m``) as ``(D_y(a) x)_i = cos(m a) x_i - sin(m a) x_{2l-i}``, elementwise. The
frame of an edge with direction ``u = (sin b sin a, cos b, sin b cos a)`` is
``R = R_y(a) R_x(b)``, which maps the y-axis onto ``u``. A rotation about x is one about y
conjugated by the fixed quarter turn ``Q`` about z (``Q e_y = e_x``), so
``D_l(R) = D_y(a) J_l D_y(b) J_l^T`` with the constant ``J_l = D_l(Q)`` (the "J trick" of
Pinchon-Hoggan and EquiformerV2). Expanding the products, every entry of ``D_l(R)`` is
``cos(m_i a) B_ij(b) - sin(m_i a) B_{2l-i,j}(b)`` where ``B(b)`` is linear in
``cos(k b), sin(k b)``: two small constant matrix products and two elementwise products
per edge, instead of e3nn's per-edge matrix exponentials (about 15x slower, design.md 8).
"""

from __future__ import annotations

from functools import cache

import torch
from e3nn import o3

# Quarter turn about z: maps the y-axis onto the x-axis, so Q R_y(b) Q^T = R_x(b).
_QUARTER_TURN = ((0.0, 1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, 1.0))


@cache
def _j_matrix64(l: int) -> torch.Tensor:
    """``D_l(Q)`` (2l+1, 2l+1) in float64.

    e3nn builds its generators in the default dtype, so switch it to float64 meanwhile.
    """
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    try:
        return _exact_zeros(o3.Irrep(l, 1).D_from_matrix(torch.tensor(_QUARTER_TURN)))
    finally:
        torch.set_default_dtype(previous)


def _exact_zeros(t: torch.Tensor) -> torch.Tensor:
    """Round-off entries (|x| < 1e-12, zero in exact arithmetic) to 0.

    Left in, they become float32 denormals that slow matrix products down 3x.
    """
    return torch.where(t.abs() < 1e-12, torch.zeros_like(t), t)


@cache
def _constants64(lmax: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Constant maps from angle tables to the packed blocks ``D_0, ..., D_lmax``.

    Returns ``beta_map`` (2 lmax + 1, 2 P) and ``alpha_map`` (2 lmax + 1, 2 P), with
    ``P = sum (2l+1)^2``: ``tb @ beta_map = [B | B with rows flipped]`` and
    ``ta @ alpha_map = [cos(m_i a) | sin(m_i a)]`` per packed entry (l, i, j), where
    ``t = [cos(0 t) .. cos(lmax t), sin(1 t) .. sin(lmax t)]``.
    """
    L = lmax
    b_map, bf_map, ca_map, sa_map = [], [], [], []
    for l in range(L + 1):
        d = 2 * l + 1
        J = _j_matrix64(l)
        m = torch.arange(d) - l
        B = torch.zeros(2 * L + 1, d, d, dtype=torch.float64)
        for n in range(d):
            a = abs(int(m[n]))
            B[a] += torch.outer(J[:, n], J[:, n])
            if a:
                B[L + a] -= int(m[n].sign()) * torch.outer(J[:, n], J[:, 2 * l - n])
        b_map.append(B.reshape(2 * L + 1, d * d))
        bf_map.append(B.flip(1).reshape(2 * L + 1, d * d))
        ca, sa = torch.zeros(2 * L + 1, d, d), torch.zeros(2 * L + 1, d, d)
        for i in range(d):
            a = abs(int(m[i]))
            ca[a, i, :] = 1.0
            if a:
                sa[L + a, i, :] = float(m[i].sign())
        ca_map.append(ca.reshape(2 * L + 1, d * d))
        sa_map.append(sa.reshape(2 * L + 1, d * d))
    beta_map = _exact_zeros(torch.cat([torch.cat(b_map, 1), torch.cat(bf_map, 1)], 1))
    alpha_map = torch.cat([torch.cat(ca_map, 1), torch.cat(sa_map, 1)], 1).double()
    return beta_map, alpha_map


def j_matrix(l: int, dtype: torch.dtype, device: torch.device | str) -> torch.Tensor:
    """The constant ``J_l`` (2l+1, 2l+1) in the requested dtype (exact in float64)."""
    return _j_matrix64(l).to(dtype=dtype, device=device)


def multiple_angles(cos: torch.Tensor, sin: torch.Tensor, lmax: int) -> torch.Tensor:
    """``[cos(0 t) .. cos(lmax t), sin(1 t) .. sin(lmax t)]`` (E, 2 lmax + 1) from (E,) inputs.

    By the angle-addition recursion (complex powers): no trigonometric call is needed.
    """
    c, s = [torch.ones_like(cos)], [torch.zeros_like(sin)]
    for _ in range(lmax):
        c, s = c + [c[-1] * cos - s[-1] * sin], s + [s[-1] * cos + c[-1] * sin]
    return torch.stack(c + s[1:], -1)


def edge_angles(vec: torch.Tensor, eps: float = 1e-12) -> tuple[torch.Tensor, ...]:
    """``(cos a, sin a, cos b, sin b)`` (E,) each, with ``vec / |vec| = angles_to_xyz(a, b)``.

    Along the y-axis ``a`` is arbitrary and taken as 0; the branch keeps gradients finite.
    """
    u = vec / vec.norm(dim=-1, keepdim=True).clamp_min(eps)
    x, y, z = u.unbind(-1)
    rho2 = x * x + z * z
    polar = rho2 <= eps * eps
    rho = torch.sqrt(torch.where(polar, torch.ones_like(rho2), rho2))
    cos_a = torch.where(polar, torch.ones_like(x), z / rho)
    sin_a = torch.where(polar, torch.zeros_like(x), x / rho)
    return cos_a, sin_a, y.clamp(-1.0, 1.0), torch.where(polar, torch.zeros_like(rho), rho)


def packed_wigner(vec: torch.Tensor, lmax: int) -> torch.Tensor:
    """``D_l(R_e)`` for l = 0..lmax packed row-major: (E, sum_l (2l+1)^2).

    ``R_e`` maps the y-axis onto ``vec_e / |vec_e|``; ``D^T x`` expresses a feature in the
    edge frame. The packed block of degree l starts at ``sum_{k<l} (2k+1)^2``.
    """
    cos_a, sin_a, cos_b, sin_b = edge_angles(vec)
    beta_map, alpha_map = (t.to(vec) for t in _constants64(lmax))
    b, b_flip = (multiple_angles(cos_b, sin_b, lmax) @ beta_map).chunk(2, -1)
    ca, sa = (multiple_angles(cos_a, sin_a, lmax) @ alpha_map).chunk(2, -1)
    return ca * b - sa * b_flip


def edge_frame_wigner(vec: torch.Tensor, lmax: int) -> list[torch.Tensor]:
    """``D_l(R_e)`` for l = 0..lmax, each (E, 2l+1, 2l+1) (views of :func:`packed_wigner`)."""
    packed = packed_wigner(vec, lmax)
    sizes = [(2 * l + 1) ** 2 for l in range(lmax + 1)]
    return [
        block.view(-1, 2 * l + 1, 2 * l + 1)
        for l, block in enumerate(packed.split(sizes, -1))
    ]


@cache
def order_major_layout(lmax: int) -> tuple[tuple[int, int], ...]:
    """``(l, m)`` of each coefficient, grouped by order: m = 0 (l = 0..lmax), then for each
    m > 0 the -m coefficients (l = m..lmax) and the +m ones. The SO(2) maps act per group."""
    layout = [(l, 0) for l in range(lmax + 1)]
    for m in range(1, lmax + 1):
        layout += [(l, -m) for l in range(m, lmax + 1)] + [(l, m) for l in range(m, lmax + 1)]
    return tuple(layout)


@cache
def _rotation_scatter_index(lmax: int) -> torch.Tensor:
    """Where each packed entry (l, i, j) of D goes in the flat (K, K) rotation matrix."""
    row = {lm: r for r, lm in enumerate(order_major_layout(lmax))}
    K = (lmax + 1) ** 2
    index = []
    for l in range(lmax + 1):
        for i in range(2 * l + 1):
            for j in range(2 * l + 1):  # D[i, j] multiplies input i into edge-frame order j
                index.append(row[l, j - l] * K + l * l + i)
    return torch.tensor(index)


def edge_rotation(vec: torch.Tensor, lmax: int) -> torch.Tensor:
    """Per-edge rotation into the edge frame, in order-major layout: (E, K, K), K = (lmax+1)^2.

    ``R @ x`` maps coefficients ``x`` (E, K, C), degree-major (e3nn order within a degree),
    to the edge frame in :func:`order_major_layout` order; ``R^T @ y`` maps back.
    """
    K = (lmax + 1) ** 2
    packed = packed_wigner(vec, lmax)
    index = _rotation_scatter_index(lmax).to(vec.device)
    rotation = packed.new_zeros(vec.shape[0], K * K).index_copy_(1, index, packed)
    return rotation.view(-1, K, K)
