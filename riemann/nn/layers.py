"""Building blocks shared by the backbones: radial embedding, norm, gate, graph attention."""

from __future__ import annotations

import math

import torch
from e3nn import o3
from e3nn.nn import Gate
from torch import nn

# e3nn's smooth_finite basis: 1.14136 e^2 soft_unit_step(1 + d) soft_unit_step(1 - d), its
# constant rounded to float32 as e3nn computes it.
SMOOTH_FINITE_SCALE = float(1.14136 * torch.exp(torch.tensor(2.0)))


class RadialEmbedding(nn.Module):
    """Smooth basis of the edge length on [0, radius], zero at the cut-off.

    Returns ``(embedding (E, basis), envelope (E,))``; the envelope goes smoothly to 0 at
    the radius so attention weights do not jump when a neighbour enters or leaves.

    The basis is e3nn's ``soft_one_hot_linspace(..., basis="smooth_finite", cutoff=True)``
    (times sqrt(basis)), computed as it is zero: ``basis`` bumps one step apart, each
    ``exp(-2 / (1 - d^2))`` within one step ``d`` of its centre, so a length meets at most
    two of them. Those two are computed and scattered, instead of every bump at every edge
    in a dozen passes over (E, basis): the graph's set-up is paid at every training step.
    """

    def __init__(self, radius: float, basis: int):
        super().__init__()
        self.radius = radius
        self.basis = basis

    def forward(self, length: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        step = self.radius / (self.basis + 1)  # centres at step, 2 step, ..., basis step
        t = length / step
        below = torch.floor(t)
        emb = length.new_zeros(len(length), self.basis)
        scale = SMOOTH_FINITE_SCALE * math.sqrt(self.basis)
        for centre in (below, below + 1):  # the two centres within one step of t
            d = t - centre
            bump = scale * torch.exp(-2 / (1 - d * d).clamp_min(1e-30))
            valid = (centre >= 1) & (centre <= self.basis)
            column = (centre - 1).clamp(0, self.basis - 1).long()[:, None]
            emb = emb.scatter_add(1, column, torch.where(valid, bump, 0.0)[:, None])
        x = (length / self.radius).clamp(max=1.0)
        envelope = 0.5 * (torch.cos(math.pi * x) + 1)  # 1 at 0, 0 at the radius
        return emb, envelope


def linear_matrix(linear: o3.Linear) -> torch.Tensor:
    """The (dim_in, dim_out) matrix of an e3nn ``Linear`` (without biases), as its value on
    the identity: applied to N points it is one matrix product, where e3nn runs a few small
    operations per irrep (on 4000 points of 8x0e + 8x1e + 8x2e: 3.6 ms against 0.5 ms, and
    0.7 ms for the matrix), and gradients reach its weights through it."""
    if linear.bias.numel():
        raise ValueError("linear_matrix takes a Linear without biases")
    w = linear.weight
    return linear(torch.eye(linear.irreps_in.dim, dtype=w.dtype, device=w.device))


def radial_mlp(basis: int, hidden: int, out: int) -> nn.Sequential:
    """MLP from the radial embedding to per-edge tensor-product weights."""
    return nn.Sequential(
        nn.Linear(basis, hidden),
        nn.SiLU(),
        nn.Linear(hidden, hidden),
        nn.SiLU(),
        nn.Linear(hidden, out),
    )


class EquivariantRMSNorm(nn.Module):
    """Per-point norm: layer norm of the scalars, RMS norm of each degree l > 0.

    Statistics are taken over channels of one point only, so the result does not depend
    on the batch and commutes with rotations (norms of irreps are invariant).
    """

    def __init__(self, irreps: o3.Irreps, eps: float = 1e-6):
        super().__init__()
        self.irreps = o3.Irreps(irreps)
        self.eps = eps
        self.scale = nn.ParameterList([nn.Parameter(torch.ones(mul)) for mul, _ in self.irreps])
        self.shift = nn.ParameterList(
            [nn.Parameter(torch.zeros(mul if ir.l == 0 else 0)) for mul, ir in self.irreps]
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = []
        for i, ((mul, ir), sl) in enumerate(zip(self.irreps, self.irreps.slices(), strict=True)):
            block = x[..., sl].reshape(*x.shape[:-1], mul, ir.dim)
            if ir.l == 0:
                block = block - block.mean(-2, keepdim=True)
                rms = block.pow(2).mean(-2, keepdim=True)
            else:
                rms = block.pow(2).sum(-1, keepdim=True).mean(-2, keepdim=True)
            block = block * torch.rsqrt(rms + self.eps) * self.scale[i][:, None]
            if ir.l == 0:
                block = block + self.shift[i][:, None]
            out.append(block.reshape(*x.shape[:-1], mul * ir.dim))
        return torch.cat(out, -1)


def gated_activation(hidden: o3.Irreps) -> Gate:
    """Gate non-linearity: SiLU on scalars, sigmoid-gated norms for degrees > 0.

    Its input irreps (``gate.irreps_in``) are the scalars, one gate scalar per gated
    irrep, then the gated irreps; its output is ``hidden``.
    """
    scalars = o3.Irreps([(mul, ir) for mul, ir in hidden if ir.l == 0])
    gated = o3.Irreps([(mul, ir) for mul, ir in hidden if ir.l > 0])
    gates = o3.Irreps([(gated.num_irreps, (0, 1))]) if gated.num_irreps else o3.Irreps("")
    return Gate(scalars, [nn.functional.silu], gates, [torch.sigmoid] * len(gates), gated)


def per_head_dot(
    irreps: o3.Irreps, heads: int, query: torch.Tensor, key: torch.Tensor
) -> torch.Tensor:
    """Invariant attention logits: (E, irreps.dim) x2 -> (E, heads), scaled by 1/sqrt(d)."""
    logits = 0
    for (mul, ir), sl in zip(irreps, irreps.slices(), strict=True):
        q = query[:, sl].reshape(-1, heads, mul // heads, ir.dim)
        k = key[:, sl].reshape(-1, heads, mul // heads, ir.dim)
        logits = logits + (q * k).sum((-1, -2))
    return logits / math.sqrt(irreps.dim / heads)


def neighbour_softmax(
    logits: torch.Tensor, envelope: torch.Tensor, dst: torch.Tensor, num_nodes: int
) -> torch.Tensor:
    """Softmax of (E, H) logits over the incoming edges of each node, damped by envelope."""
    heads = logits.shape[1]
    index = dst[:, None].expand(-1, heads)
    peak = torch.full((num_nodes, heads), -torch.inf, dtype=logits.dtype, device=logits.device)
    peak = peak.scatter_reduce(0, index, logits, reduce="amax", include_self=True)
    w = torch.exp(logits - peak[dst]) * envelope[:, None]
    total = torch.zeros_like(peak).index_add_(0, dst, w)
    return w / total[dst].clamp_min(1e-12)


def aggregate_heads(
    irreps: o3.Irreps,
    heads: int,
    alpha: torch.Tensor,
    values: torch.Tensor,
    dst: torch.Tensor,
    num_nodes: int,
) -> torch.Tensor:
    """Sum of attention-weighted edge values per node; head h weighs its share of channels."""
    weighted = []
    for (mul, ir), sl in zip(irreps, irreps.slices(), strict=True):
        v = values[:, sl].reshape(-1, heads, mul // heads, ir.dim)
        weighted.append((v * alpha[:, :, None, None]).reshape(-1, mul * ir.dim))
    msg = torch.cat(weighted, -1)
    out = torch.zeros((num_nodes, irreps.dim), dtype=msg.dtype, device=msg.device)
    return out.index_add_(0, dst, msg)


def dense_neighbour_softmax(logits: torch.Tensor, envelope: torch.Tensor) -> torch.Tensor:
    """:func:`neighbour_softmax` on a dense table: logits (..., N, k) over each node's k
    neighbour slots, damped by envelope (N, k); slots of envelope 0 (empty) get weight 0."""
    dead = envelope <= 0
    peak = logits.masked_fill(dead, -torch.inf).amax(-1, keepdim=True)
    w = torch.exp((logits - peak).masked_fill(dead, -torch.inf)) * envelope
    return w / w.sum(-1, keepdim=True).clamp_min(1e-12)
