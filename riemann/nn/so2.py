"""The fast backbone: eSCN / EquiformerV2-style SO(2)-reduced graph attention.

A tensor product of a neighbour's features with the spherical harmonics of the edge is,
once both are expressed in a frame whose y-axis (e3nn's polar axis) is the edge
direction, a linear map that only mixes coefficients of the same order ``m`` (Passaro and
Zitnick, ICML 2023). So each layer rotates the source features into the edge frame
(Wigner-D matrices built once per graph, :mod:`riemann.nn.wigner`), scales them by a
radial MLP of the edge length, applies one shared linear map per order (a complex
multiplication for ``m > 0``, which commutes with rotations about the edge), and rotates
the keys and values back. Cost per edge is O(L^3) instead of the O(L^6) of Clebsch-Gordan
products. Attention, norm, gate and residual are those of :mod:`riemann.nn.tp`.
"""

from __future__ import annotations

import torch
from e3nn import o3
from torch import nn

from riemann.nn.backbone import (
    BackboneConfig,
    EquivariantBackbone,
    hidden_irreps,
    register_backbone,
)
from riemann.nn.graph import Graph
from riemann.nn.layers import (
    EquivariantRMSNorm,
    RadialEmbedding,
    aggregate_heads,
    gated_activation,
    neighbour_softmax,
    per_head_dot,
    radial_mlp,
)
from riemann.nn.wigner import edge_frame_wigner


def _uniform_multiplicity(irreps: o3.Irreps) -> tuple[int, int]:
    """``(channels, lmax)`` of irreps that hold every degree 0..lmax with one multiplicity."""
    muls = {ir.l: mul for mul, ir in irreps}
    lmax = max(muls)
    if sorted(muls) != list(range(lmax + 1)) or len(set(muls.values())) != 1 or len(
        muls
    ) != len(irreps):
        raise ValueError(f"SO(2) layers need 'Cx0e+Cx1e+...+CxLe' inputs, got {irreps}")
    return muls[0], lmax


class SO2Linear(nn.Module):
    """Edge-frame linear map: ``c_in`` channels of degrees 0..l_in -> ``out[l]`` of degree l.

    Order m (|m| <= min(l_in, l)) only feeds order m; the +-m pair transforms like a
    complex number under rotations about the edge, so ``W1 + i W2`` acting on
    ``x_{-m} + i x_{+m}`` is the most general equivariant map. Inputs are first scaled by
    per-edge radial weights, one per (m, l_in, channel), shared by +-m (EquiformerV2).
    """

    def __init__(self, c_in: int, l_in: int, out: list[int]):
        super().__init__()
        self.c_in, self.l_in, self.out = c_in, l_in, list(out)
        self.mmax = min(l_in, len(out) - 1)
        self.linears = nn.ModuleList(
            [nn.Linear((l_in + 1) * c_in, sum(out), bias=False)]
            + [
                nn.Linear((l_in - m + 1) * c_in, 2 * sum(out[m:]), bias=False)
                for m in range(1, self.mmax + 1)
            ]
        )
        self.radial_sizes = [(l_in - m + 1) * c_in for m in range(self.mmax + 1)]

    @property
    def radial_numel(self) -> int:
        return sum(self.radial_sizes)

    def forward(self, x: list[torch.Tensor], radial: torch.Tensor) -> list[torch.Tensor]:
        """``x[l]`` (E, c_in, 2l+1) in the edge frame, ``radial`` (E, radial_numel).

        Returns ``y[l]`` (E, out[l], 2l+1) in the edge frame.
        """
        E = radial.shape[0]
        r = radial.split(self.radial_sizes, dim=-1)
        x0 = torch.cat([x[l][:, :, l] for l in range(self.l_in + 1)], -1)
        y0 = self.linears[0](x0 * r[0]).split(self.out, -1)
        # columns[l][i] is the coefficient of order i - l of output degree l: (E, out[l]).
        columns = [[None] * (2 * l + 1) for l in range(len(self.out))]
        for l, y in enumerate(y0):
            columns[l][l] = y
        for m in range(1, self.mmax + 1):
            ls = range(m, self.l_in + 1)
            xm = torch.stack(
                [torch.cat([x[l][:, :, l - m] for l in ls], -1),
                 torch.cat([x[l][:, :, l + m] for l in ls], -1)],
                1,
            )  # (E, 2, n * c_in): orders -m, +m
            a, b = (self.linears[m](xm * r[m][:, None])).chunk(2, -1)
            neg = (a[:, 0] - b[:, 1]).split(self.out[m:], -1)
            pos = (b[:, 0] + a[:, 1]).split(self.out[m:], -1)
            for l, yn, yp in zip(range(m, len(self.out)), neg, pos, strict=True):
                columns[l][l - m], columns[l][l + m] = yn, yp
        out = []
        for l, cols in enumerate(columns):
            zero = radial.new_zeros(E, self.out[l])
            out.append(torch.stack([zero if c is None else c for c in cols], -1))
        return out


class SO2AttentionLayer(nn.Module):
    """One equivariant graph-attention layer, ``irreps_node -> hidden``, via SO(2) maps."""

    def __init__(self, irreps_node: o3.Irreps, config: BackboneConfig):
        super().__init__()
        c, lmax = config.channels, config.max_degree
        self.heads, self.channels, self.lmax = config.heads, c, lmax
        self.hidden = hidden_irreps(c, lmax)
        self.gate = gated_activation(self.hidden)
        self.irreps_pre_gate = self.gate.irreps_in
        self.num_gates = self.irreps_pre_gate.dim - self.hidden.dim
        self.c_in, self.l_in = _uniform_multiplicity(o3.Irreps(irreps_node))
        # Keys (c channels per degree) and values (c per degree, plus the gate scalars).
        out = [2 * c + self.num_gates] + [2 * c] * lmax
        self.conv = SO2Linear(self.c_in, self.l_in, out)
        self.radial = radial_mlp(config.radial_basis, config.radial_hidden, self.conv.radial_numel)
        self.query = o3.Linear(irreps_node, self.hidden)
        self.self_interaction = o3.Linear(irreps_node, self.irreps_pre_gate)
        self.norm = EquivariantRMSNorm(self.irreps_pre_gate)
        self.residual = o3.Irreps(irreps_node) == self.hidden

    def edge_messages(
        self, h: torch.Tensor, graph: Graph, wigner: list[torch.Tensor], emb: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(key (E, hidden.dim), value (E, pre_gate.dim))`` in the global frame."""
        x = h[graph.src]
        blocks, start = [], 0
        for l in range(self.l_in + 1):
            block = x[:, start : start + self.c_in * (2 * l + 1)].reshape(-1, self.c_in, 2 * l + 1)
            blocks.append(block if l == 0 else torch.bmm(block, wigner[l]))  # D^T x
            start += self.c_in * (2 * l + 1)
        y = self.conv(blocks, self.radial(emb))
        c, E = self.channels, x.shape[0]
        y = [y[0]] + [torch.bmm(y[l], wigner[l].transpose(1, 2)) for l in range(1, len(y))]
        key = torch.cat([yl[:, :c].reshape(E, -1) for yl in y], -1)
        value = torch.cat([yl[:, c:].reshape(E, -1) for yl in y], -1)
        return key, value

    def forward(
        self, h: torch.Tensor, graph: Graph, wigner: list[torch.Tensor], emb: torch.Tensor,
        envelope: torch.Tensor,
    ) -> torch.Tensor:
        """``h`` (N, irreps_node.dim) -> (N, hidden.dim); ``wigner[l]`` (E, 2l+1, 2l+1)."""
        key, value = self.edge_messages(h, graph, wigner, emb)
        logits = per_head_dot(self.hidden, self.heads, self.query(h)[graph.dst], key)
        alpha = neighbour_softmax(logits, envelope, graph.dst, graph.num_nodes)
        msg = aggregate_heads(
            self.irreps_pre_gate, self.heads, alpha, value, graph.dst, graph.num_nodes
        )
        out = self.gate(self.norm(msg + self.self_interaction(h)))
        return out + h if self.residual else out


@register_backbone("so2")
class SO2Backbone(EquivariantBackbone):
    """Stack of :class:`SO2AttentionLayer` with a linear read-out to ``irreps_out``."""

    def __init__(self, irreps_in: o3.Irreps, irreps_out: o3.Irreps, config: BackboneConfig):
        super().__init__(irreps_in, irreps_out, config)
        hidden = hidden_irreps(config.channels, config.max_degree)
        self.embed = o3.Linear(self.irreps_in, o3.Irreps([(config.channels, (0, 1))]))
        self.radial_embedding = RadialEmbedding(config.radius, config.radial_basis)
        irreps = self.embed.irreps_out
        layers = []
        for _ in range(config.layers):
            layers.append(SO2AttentionLayer(irreps, config))
            irreps = hidden
        self.layers = nn.ModuleList(layers)
        self.readout = o3.Linear(hidden, self.irreps_out)

    def forward_graph(self, features: torch.Tensor, graph: Graph) -> torch.Tensor:
        wigner = edge_frame_wigner(graph.vec, self.config.max_degree)
        emb, envelope = self.radial_embedding(graph.length)
        h = self.embed(features)
        for layer in self.layers:
            h = layer(h, graph, wigner, emb, envelope)
        return self.readout(h)
