"""Wigner-D matrices of per-edge frames, factored so that no matrix exponential is needed.

e3nn's polar axis is y: a rotation about y acts on the real basis of degree ``l`` (index
``i = l + m``) as ``(D_y(a) x)_i = cos(m a) x_i - sin(m a) x_{2l-i}``, elementwise. The
frame of an edge with direction ``u = (sin b sin a, cos b, sin b cos a)`` is
``R = R_y(a) R_x(b)``, which maps the y-axis onto ``u``. A rotation about x is one about y
conjugated by the fixed quarter turn ``Q`` about z (``Q e_y = e_x``), so
``D_l(R) = D_y(a) J_l D_y(b) J_l^T`` with the constant ``J_l = D_l(Q)`` (the "J trick" of
Pinchon-Hoggan and EquiformerV2). :class:`EdgeFrames` applies that product as it stands:
two products with the constant ``J`` (one matrix for all edges) and two elementwise
rotations about y, never a per-edge matrix: no matrix exponentials (e3nn's way, about 15x
slower, design.md 8) and no batch of tiny per-edge matrix products either.
"""

from __future__ import annotations

from dataclasses import dataclass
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


@cache
def order_major_layout(lmax: int) -> tuple[tuple[int, int], ...]:
    """``(l, m)`` of each coefficient, grouped by order: m = 0 (l = 0..lmax), then for each
    m > 0 the -m coefficients (l = m..lmax) and the +m ones. The SO(2) maps act per group."""
    layout = [(l, 0) for l in range(lmax + 1)]
    for m in range(1, lmax + 1):
        layout += [(l, -m) for l in range(m, lmax + 1)] + [(l, m) for l in range(m, lmax + 1)]
    return tuple(layout)


@cache
def frame_constants(lmax: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """In order-major layout: ``J`` (K, K) (block-diagonal ``J_l``), each row's partner
    ``(l, -m)`` (K,), and the map (2 lmax + 1, 2K) from :func:`multiple_angles` to the
    row tables ``[cos(m_r t) | sin(m_r t)]``."""
    layout = order_major_layout(lmax)
    row = {lm: r for r, lm in enumerate(layout)}
    K = len(layout)
    J = torch.zeros(K, K, dtype=torch.float64)
    for l in range(lmax + 1):
        Jl = _j_matrix64(l)
        for i in range(2 * l + 1):
            for j in range(2 * l + 1):
                J[row[l, i - l], row[l, j - l]] = Jl[i, j]
    partner = torch.tensor([row[l, -m] for l, m in layout])
    tables = torch.zeros(2 * lmax + 1, 2 * K, dtype=torch.float64)
    for r, (_, m) in enumerate(layout):
        tables[abs(m), r] = 1.0
        if m:
            tables[lmax + abs(m), K + r] = 1.0 if m > 0 else -1.0
    return J, partner, tables


@dataclass
class EdgeFrames:
    """The rotation of every edge into its frame, kept as angle tables, not matrices.

    Features here are (K, C, E): order-major coefficients (:func:`order_major_layout`),
    channels, edges last, so that every step below is one large operation. With
    ``D(R_e) = D_y(a) J D_y(b) J^T`` (module docstring), a feature enters the edge frame as
    ``D(R_e)^T x = J D_y(-b) J^T D_y(-a) x``: two products with the constant ``J`` shared by
    all edges, and two elementwise rotations about y, ``D_y(t) x = cos(m t) x - sin(m t)
    x[partner]``. That is 4 K floats of tables per edge instead of a (K, K) matrix (0.4 kB
    instead of 2.5 kB at degree 4) and no batch of tiny matrix products.
    """

    cos_a: torch.Tensor  # (K, 1, E): cos(m_r a) of each row r and edge
    sin_a: torch.Tensor  # (K, 1, E): sin(m_r a), signed by m_r
    cos_b: torch.Tensor
    sin_b: torch.Tensor
    j: torch.Tensor  # (K, K) constant
    partner: torch.Tensor  # (K,) row of (l, -m)
    pattern: tuple  # partners and nonzeros of J and J^T as Python constants (compiled path)

    @classmethod
    def from_vectors(cls, vec: torch.Tensor, lmax: int) -> EdgeFrames:
        """Frames of edges ``vec`` (E, 3): ``R_e`` maps the y-axis onto ``vec_e / |vec_e|``."""
        J, partner, _ = frame_constants(lmax)
        tables = cls.tables(vec, lmax).unsqueeze(1).chunk(4)
        return cls(*tables, J.to(vec), partner.to(vec.device), _sparse_pattern(lmax))

    @staticmethod
    def tables(vec: torch.Tensor, lmax: int) -> torch.Tensor:
        """The four tables of edges ``vec`` (E, 3) in one (4K, E) tensor, edges last:
        ``cos(m_r a)``, ``sin(m_r a)``, ``cos(m_r b)``, ``sin(m_r b)`` (rows r of the layout)."""
        tables = frame_constants(lmax)[2].to(vec)
        cos_a, sin_a, cos_b, sin_b = edge_angles(vec)
        return torch.cat(
            [tables.T @ multiple_angles(c, s, lmax).T for c, s in ((cos_a, sin_a), (cos_b, sin_b))]
        )

    def split(self, edges: list[int]) -> list[EdgeFrames]:
        """The frames of consecutive runs of ``edges[i]`` edges, each contiguous (so that
        compiled code sees the same strides for every run and every graph)."""
        tables = (t.split(edges, -1) for t in (self.cos_a, self.sin_a, self.cos_b, self.sin_b))
        return [
            EdgeFrames(*(t.contiguous() for t in run), self.j, self.partner, self.pattern)
            for run in zip(*tables, strict=True)
        ]

    def _about_y(self, x: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor, sign: float):
        """``D_y(sign * t) x`` for x (K', C, E), rows the first K' of the layout."""
        rows = x.shape[0]
        partner = x.index_select(0, self.partner[:rows])
        return torch.addcmul(x * cos[:rows], partner, sin[:rows], value=-sign)

    def _j(self, x: torch.Tensor, transpose: bool) -> torch.Tensor:
        """``J x`` or ``J^T x`` for x (K', C, E) (first K' rows) -> (K, C, E)."""
        j = self.j.T if transpose else self.j
        return (j[:, : x.shape[0]] @ x.flatten(1)).view(j.shape[0], *x.shape[1:])

    def to_edge(self, x: torch.Tensor) -> torch.Tensor:
        """Global-frame features (K, C, E) -> the same in each edge's frame."""
        if torch.compiler.is_compiling():
            rows = self._rows_about_y(list(x.unbind(0)), self.cos_a, self.sin_a, -1.0)
            rows = self._rows_j(rows, transpose=True)
            rows = self._rows_about_y(rows, self.cos_b, self.sin_b, -1.0)
            return torch.stack(self._rows_j(rows, transpose=False))
        x = self._j(self._about_y(x, self.cos_a, self.sin_a, -1.0), transpose=True)
        return self._j(self._about_y(x, self.cos_b, self.sin_b, -1.0), transpose=False)

    def from_edge(self, y: torch.Tensor) -> torch.Tensor:
        """Edge-frame features (K', C, E), the first K' rows of the layout (the rest zero)
        -> (K, C, E) in the global frame. ``K' = lmax + 1`` are the m = 0 rows."""
        if torch.compiler.is_compiling():
            rows = self._rows_j(list(y.unbind(0)), transpose=True)
            rows = self._rows_j(self._rows_about_y(rows, self.cos_b, self.sin_b, 1.0), False)
            return torch.stack(self._rows_about_y(rows, self.cos_a, self.sin_a, 1.0))
        y = self._j(y, transpose=True)
        y = self._j(self._about_y(y, self.cos_b, self.sin_b, 1.0), transpose=False)
        return self._about_y(y, self.cos_a, self.sin_a, 1.0)

    # Under torch.compile the same steps are written out row by row, over the nonzeros of
    # J only (45 of 625 at degree 4), so that inductor fuses each rotation into one loop
    # over (C, E) instead of dense products with J: on one run of 1024 edges at degree 4,
    # 1.3 ms against 2.0 ms for the compiled dense form and 3.2 ms eager (measured once,
    # by a script that timed SO2 attention on runs of the paper preset's phi).
    def _rows_about_y(
        self, rows: list[torch.Tensor], cos: torch.Tensor, sin: torch.Tensor, sign: float
    ) -> list[torch.Tensor]:
        partner = self.pattern[0]
        return [cos[r] * rows[r] - sign * sin[r] * rows[partner[r]] for r in range(len(rows))]

    def _rows_j(self, rows: list[torch.Tensor], transpose: bool) -> list[torch.Tensor]:
        pattern = self.pattern[2 if transpose else 1]
        out = []
        for terms in pattern:
            products = [w * rows[s] for s, w in terms if s < len(rows)]
            out.append(sum(products[1:], products[0]) if products else rows[0] * 0.0)
        return out


@cache
def _sparse_pattern(lmax: int) -> tuple[tuple[int, ...], tuple, tuple]:
    """For the order-major layout: each row's partner, and the nonzeros ``(column,
    weight)`` of each row of J and of J^T, as Python constants."""
    J, partner, _ = frame_constants(lmax)
    K = len(partner)

    def rows(m: torch.Tensor) -> tuple:
        return tuple(
            tuple((int(s), float(m[r, s])) for s in torch.nonzero(m[r]).flatten()) for r in range(K)
        )

    return tuple(partner.tolist()), rows(J), rows(J.T)
