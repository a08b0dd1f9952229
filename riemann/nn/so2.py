"""The fast backbone: eSCN / EquiformerV2-style SO(2)-reduced graph attention.

A tensor product of a neighbour's features with the spherical harmonics of the edge is,
once both are expressed in a frame whose y-axis (e3nn's polar axis) is the edge
direction, a linear map that only mixes coefficients of the same order ``m`` (Passaro and
Zitnick, ICML 2023). So each layer rotates the source features into the edge frame (one
batched product with a per-edge rotation built once per graph, :mod:`riemann.nn.wigner`),
scales them by a radial MLP of the edge length, applies one shared linear map per order
(a complex multiplication for ``m > 0``, which commutes with rotations about the edge)
and rotates the message back: O(L^3) work per edge instead of the O(L^6) of
Clebsch-Gordan products.

Attention, norm, gate and residual follow :mod:`riemann.nn.tp`, with one saving: the
message itself serves as the key (the query is a learned linear map of the centre, so
``<W_q h, W_k m> = <W_k^T W_q h, m>`` loses nothing) and the value map is applied after
the neighbour sum (a linear map commutes with it), so no per-edge key/value products.

Per edge, features are stored as (K, C): K = (L+1)^2 coefficients (degree-major, e3nn's
order within a degree), C channels last, so that rotations are batched matrix products
and each order's coefficients are one contiguous slice in the edge frame.
"""

from __future__ import annotations

import math

import torch
from e3nn import o3
from torch import nn
from torch.nn import functional as F
from torch.utils.checkpoint import checkpoint

from riemann.nn.backbone import (
    BackboneConfig,
    LayerStack,
    hidden_irreps,
    register_backbone,
)
from riemann.nn.graph import Graph
from riemann.nn.layers import (
    EquivariantRMSNorm,
    gated_activation,
    neighbour_softmax,
    radial_mlp,
)
from riemann.nn.wigner import edge_rotation, order_major_layout

# Edges per run of the per-edge work: a run's intermediates (about 2 kB per edge at
# degree 4, 8 channels) then stay in cache;
# ``python -m riemann.bench --sections chunks`` measures the choice.
EDGES_PER_CHUNK = 2048


def coefficient_index(channels: int, lmax: int) -> torch.Tensor:
    """Permutation from e3nn layout (degree blocks of (C, 2l+1)) to (K, C) layout: (K*C,)."""
    index = []
    for l in range(lmax + 1):
        start = channels * l * l
        index += [start + c * (2 * l + 1) + i for i in range(2 * l + 1) for c in range(channels)]
    return torch.tensor(index)  # index[k * C + c]: e3nn position of coefficient k, channel c


class SO2Convolution(nn.Module):
    """Edge-frame linear map from (E, K_in, C) coefficients (order-major) to the message.

    Order m only feeds order m; the +-m pair transforms like ``x_{-m} + i x_{+m}`` under
    rotations about the edge, so multiplying it by ``W1 + i W2`` is the most general
    equivariant map. Inputs are first scaled by per-edge radial weights, one per
    (m, l_in, channel) and shared by +-m (EquiformerV2). Inputs are either scalars
    (``l_in = 0``: only m = 0 is fed) or every degree up to ``lmax``. Output: ``gates``
    scalars (E, G) and the order-major message (E, K_out, C), only m = 0 rows when
    ``l_in = 0``.
    """

    def __init__(self, l_in: int, gates: int, config: BackboneConfig):
        super().__init__()
        C, lmax = config.channels, config.max_degree
        if l_in not in (0, lmax):
            raise ValueError(f"SO2Convolution supports l_in = 0 or {lmax}, got {l_in}")
        self.channels, self.l_in, self.gates = C, l_in, gates
        counts = [l_in + 1] + [l_in - m + 1 for m in range(1, l_in + 1)]  # degrees per order
        self.chunks = [counts[0] * C] + [2 * n * C for n in counts[1:]]
        self.w0 = nn.Parameter(
            torch.randn(gates + (lmax + 1) * C, counts[0] * C) / math.sqrt(counts[0] * C)
        )
        self.w_re = nn.ParameterList()
        self.w_im = nn.ParameterList()
        for m in range(1, l_in + 1):
            n_in, n_out = counts[m] * C, (lmax - m + 1) * C
            self.w_re.append(nn.Parameter(torch.randn(n_out, n_in) / math.sqrt(2 * n_in)))
            self.w_im.append(nn.Parameter(torch.randn(n_out, n_in) / math.sqrt(2 * n_in)))
        # Radial weight of each input entry (order-major row, channel): +-m share one.
        layout = order_major_layout(l_in)
        tied = {lm: r for r, lm in enumerate(lm for lm in layout if lm[1] >= 0)}
        share = [tied[l, abs(m)] * C + c for (l, m) in layout for c in range(C)]
        self.register_buffer("radial_index", torch.tensor(share), persistent=False)
        self.radial = radial_mlp(config.radial_basis, config.radial_hidden, len(tied) * C)

    def maps(self) -> tuple[torch.Tensor, torch.Tensor, list[torch.Tensor]]:
        """What every run of edges shares, built once per layer call: the radial MLP's last
        layer with one row per input entry (rows tied for +-m), and each order's block
        matrix ``[[W1, -W2], [W2, W1]]``."""
        last = self.radial[-1]
        blocks = [
            torch.cat([torch.cat([re, -im], 1), torch.cat([im, re], 1)], 0)
            for re, im in zip(self.w_re, self.w_im, strict=True)
        ]
        return last.weight[self.radial_index], last.bias[self.radial_index], blocks

    def forward(
        self, x: torch.Tensor, emb: torch.Tensor,
        maps: tuple[torch.Tensor, torch.Tensor, list[torch.Tensor]],
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x`` (E, K_in, C) in the edge frame, ``emb`` (E, radial_basis), ``maps`` from
        :meth:`maps` -> (gates, message)."""
        E, C = x.shape[0], self.channels
        radial_weight, radial_bias, blocks = maps
        scale = F.linear(self.radial[:-1](emb), radial_weight, radial_bias)  # (E, K_in * C)
        xs = (x.reshape(E, -1) * scale).split(self.chunks, -1)
        y0 = xs[0] @ self.w0.T
        gates, ys = y0[:, : self.gates], [y0[:, self.gates :]]
        # [y_-, y_+] = [x_-, x_+] @ [[W1, W2], [-W2, W1]]^T, i.e. (W1 + iW2)(x_- + ix_+).
        ys += [xm @ w.T for xm, w in zip(xs[1:], blocks, strict=True)]
        return gates, torch.cat(ys, -1).view(E, -1, C)


class SO2AttentionLayer(nn.Module):
    """One equivariant graph-attention layer, ``irreps_node -> hidden``, via SO(2) maps.

    With ``recompute`` set (the config's, or :func:`set_recompute`), training keeps none of the
    per-edge intermediates of :meth:`attend` and recomputes them in the backward pass:
    about a third more time, and per-edge memory of one layer instead of all of them
    (30 kB per edge and layer at degree 4, 8 channels, measured by ``riemann.bench``).
    """

    def __init__(self, irreps_node: o3.Irreps, config: BackboneConfig):
        super().__init__()
        self.recompute = config.recompute
        C, lmax = config.channels, config.max_degree
        self.heads, self.channels = config.heads, C
        irreps_node = o3.Irreps(irreps_node)
        if irreps_node == o3.Irreps([(C, (0, 1))]):
            self.l_in = 0
        elif irreps_node == hidden_irreps(C, lmax):
            self.l_in = lmax
        else:
            raise ValueError(
                f"SO(2) layers take {C}x0e or {hidden_irreps(C, lmax)}, got {irreps_node}"
            )
        self.hidden = hidden_irreps(C, lmax)
        self.gate = gated_activation(self.hidden)
        self.irreps_pre_gate = self.gate.irreps_in
        self.num_gates = self.irreps_pre_gate.dim - self.hidden.dim
        self.conv = SO2Convolution(self.l_in, self.num_gates, config)
        self.query = o3.Linear(irreps_node, self.hidden)
        self.value = o3.Linear(self.irreps_pre_gate, self.irreps_pre_gate)
        self.self_interaction = o3.Linear(irreps_node, self.irreps_pre_gate)
        self.norm = EquivariantRMSNorm(self.irreps_pre_gate)
        self.residual = irreps_node == self.hidden
        self.logit_scale = 1 / math.sqrt(self.hidden.dim / self.heads)  # as per_head_dot
        self.register_buffer("to_coefficients", coefficient_index(C, lmax), persistent=False)
        self.register_buffer(
            "from_coefficients", torch.argsort(coefficient_index(C, lmax)), persistent=False
        )

    def attend(
        self, x: torch.Tensor, q: torch.Tensor, src: torch.Tensor, dst: torch.Tensor,
        rotation: torch.Tensor, emb: torch.Tensor, envelope: torch.Tensor,
        maps: tuple[torch.Tensor, torch.Tensor, list[torch.Tensor]],
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The per-edge work for the nodes of ``q``: messages, attention, neighbour sums.

        ``x`` (N_src, K_in, C) source features and ``q`` (N, K, H, C/H) queries of the
        ``N`` destination nodes, channels last; ``src`` indexes ``x``, ``dst`` indexes
        ``q`` and holds every edge into those nodes; ``rotation`` (E, K, K) per edge
        (:func:`~riemann.nn.wigner.edge_rotation`); ``maps`` from
        :meth:`SO2Convolution.maps`. Returns the attention-weighted sums of the messages
        (N, K * C) and of the gate scalars (N, G). Tensors only, so ``torch.compile`` can
        take it alone (e3nn's irreps objects break dynamo's guards).
        """
        N, C, H = q.shape[0], self.channels, self.heads
        x = x[src]
        if self.l_in:
            x = torch.bmm(rotation, x)  # edge frame, order-major
        gates, y = self.conv(x, emb, maps)
        # Back to the global frame: R^T y (only the m = 0 rows exist for scalar inputs).
        msg = torch.bmm(rotation[:, : y.shape[1]].transpose(1, 2), y)
        msg = msg.view(-1, q.shape[1], H, C // H)
        logits = (q[dst] * msg).sum((1, 3))
        alpha = neighbour_softmax(logits * self.logit_scale, envelope, dst, N)
        weighted = (msg * alpha[:, None, :, None]).flatten(1)
        gates = (gates.view(-1, H, self.num_gates // H) * alpha[:, :, None]).flatten(1)
        total = weighted.new_zeros(N, weighted.shape[1]).index_add_(0, dst, weighted)
        return total, gates.new_zeros(N, self.num_gates).index_add_(0, dst, gates)

    def attend_in_chunks(
        self, x: torch.Tensor, q: torch.Tensor, graph: Graph, rotation: torch.Tensor,
        emb: torch.Tensor, envelope: torch.Tensor, chunks: list[tuple[int, int, int, int]],
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`attend` one run of nodes at a time (:meth:`Graph.node_chunks`): the
        per-edge intermediates of a run stay in cache instead of streaming through memory,
        and with ``recompute`` only one run's are held at a time in the backward pass."""
        recompute = self.recompute and torch.is_grad_enabled()
        maps = self.conv.maps()
        totals, gate_totals = [], []
        for n0, n1, e0, e1 in chunks:
            args = (x, q[n0:n1], graph.src[e0:e1], graph.dst[e0:e1] - n0,
                    rotation[e0:e1], emb[e0:e1], envelope[e0:e1], maps)
            if recompute:
                total, gates = checkpoint(self.attend, *args, use_reentrant=False)
            else:
                total, gates = self.attend(*args)
            totals.append(total)
            gate_totals.append(gates)
        return torch.cat(totals), torch.cat(gate_totals)

    def forward(
        self, h: torch.Tensor, graph: Graph, rotation: torch.Tensor, emb: torch.Tensor,
        envelope: torch.Tensor, chunks: list[tuple[int, int, int, int]] | None = None,
    ) -> torch.Tensor:
        """``h`` (N, irreps_node.dim) -> (N, hidden.dim); ``rotation`` (E, K, K) per edge;
        ``chunks`` from ``graph.node_chunks`` (computed here when not given)."""
        N, C, H = graph.num_nodes, self.channels, self.heads
        if chunks is None:
            chunks = graph.node_chunks(EDGES_PER_CHUNK)
        x = h.index_select(1, self.to_coefficients[: h.shape[1]]).view(N, -1, C)
        q = self.query(h).index_select(1, self.to_coefficients).view(N, -1, H, C // H)
        total, total_gates = self.attend_in_chunks(x, q, graph, rotation, emb, envelope, chunks)
        coeffs = total.index_select(1, self.from_coefficients)  # e3nn layout of hidden
        summed = torch.cat([coeffs[:, :C], total_gates, coeffs[:, C:]], -1)  # pre-gate layout
        out = self.gate(self.norm(self.value(summed) + self.self_interaction(h)))
        return out + h if self.residual else out


@register_backbone("so2")
class SO2Backbone(LayerStack):
    """Stack of :class:`SO2AttentionLayer` with a linear read-out to ``irreps_out``."""

    layer_type = SO2AttentionLayer

    def forward_graph(self, features: torch.Tensor, graph: Graph) -> torch.Tensor:
        rotation = edge_rotation(graph.vec, self.config.max_degree)
        emb, envelope = self.radial_embedding(graph.length)
        chunks = graph.node_chunks(EDGES_PER_CHUNK)
        h = self.embed(features)
        for layer in self.layers:
            h = layer(h, graph, rotation, emb, envelope, chunks)
        return self.readout(h)


def set_recompute(module: nn.Module, enabled: bool = True) -> None:
    """Trade time for memory in every SO(2) layer of ``module`` (see SO2AttentionLayer)."""
    for layer in module.modules():
        if isinstance(layer, SO2AttentionLayer):
            layer.recompute = enabled
