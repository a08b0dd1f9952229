"""The fast backbone: eSCN / EquiformerV2-style SO(2)-reduced graph attention.

A tensor product of a neighbour's features with the spherical harmonics of the edge is,
once both are expressed in a frame whose y-axis (e3nn's polar axis) is the edge
direction, a linear map that only mixes coefficients of the same order ``m`` (Passaro and
Zitnick, ICML 2023). So each layer rotates the source features into the edge frame
(:class:`~riemann.nn.wigner.EdgeFrames`, built once per graph and shared by the layers),
scales them by a radial MLP of the edge length, applies one shared linear map per order
(a complex multiplication for ``m > 0``, which commutes with rotations about the edge)
and rotates the message back: O(L^3) work per edge instead of the O(L^6) of
Clebsch-Gordan products.

Attention, norm, gate and residual follow :mod:`riemann.nn.tp`, with one saving: the
message itself serves as the key (the query is a learned linear map of the centre, so
``<W_q h, W_k m> = <W_k^T W_q h, m>`` loses nothing) and the value map is applied after
the neighbour sum (a linear map commutes with it), so no per-edge key/value products.

Per-edge features are (K, C, E): K = (L+1)^2 coefficients in the order-major layout of
:func:`~riemann.nn.wigner.order_major_layout`, C channels, edges last. Nodes are taken in runs
(:func:`build_neighbourhood`) whose incoming edges fill a dense table of k slots per node
(:meth:`Graph.neighbour_table`), so the softmax over neighbours and the neighbour sum are
reductions over the last axis, and every step (rotations, radial MLP, SO(2) maps) is one
large product or elementwise operation over a run of edges. That is the path with
gradients (training). Inference on the CPU runs the same function through the fused C++
kernel of :mod:`riemann.nn.fused` instead (:class:`EdgeBlocks`), which keeps each node's
per-edge work in cache.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import NamedTuple

import torch
from e3nn import o3
from torch import nn
from torch.nn import functional as F
from torch.utils.checkpoint import checkpoint

from riemann.nn import fused
from riemann.nn.backbone import (
    BackboneConfig,
    LayerStack,
    hidden_irreps,
    register_backbone,
)
from riemann.nn.graph import Graph
from riemann.nn.layers import (
    EquivariantRMSNorm,
    RadialEmbedding,
    dense_neighbour_softmax,
    gated_activation,
    radial_mlp,
)
from riemann.nn.wigner import EdgeFrames, frame_constants, order_major_layout

# Edges per run of the per-edge work at degree 4: a run's intermediates (about 1 kB per
# edge and tensor at degree 4, 8 channels) then stay in cache;
# ``python -m riemann.bench --sections chunks`` measures the choice. Lower degrees take
# proportionally more edges per run (the same bytes), and so fewer operations.
EDGES_PER_CHUNK = 1024


def edges_per_run(max_degree: int) -> int:
    """:data:`EDGES_PER_CHUNK` scaled to the (max_degree + 1)^2 coefficients per channel."""
    return EDGES_PER_CHUNK * 25 // (max_degree + 1) ** 2


def coefficient_index(channels: int, lmax: int) -> torch.Tensor:
    """Permutation from e3nn layout (degree blocks of (C, 2l+1)) to (K, C) layout, K in
    order-major order (:func:`order_major_layout`): (K*C,)."""
    index = [
        channels * l * l + c * (2 * l + 1) + l + m
        for l, m in order_major_layout(lmax) for c in range(channels)
    ]
    return torch.tensor(index)  # index[k * C + c]: e3nn position of coefficient k, channel c


@dataclass
class Run:
    """``n`` destination nodes whose incoming edges are processed together, in ``k`` slots
    each (the largest in-degree among them; empty slots weigh nothing)."""

    nodes: torch.Tensor  # (n,) destination nodes, N for padding
    src: torch.Tensor  # (n * k,) source node of each slot
    frames: EdgeFrames  # of the n * k slots
    emb: torch.Tensor  # (n * k, radial_basis)
    envelope: torch.Tensor  # (n, k), 0 in empty slots


@dataclass
class Neighbourhood:
    """What every layer of one network shares, built once per graph
    (:func:`build_neighbourhood`): runs of equally many nodes, taken in order of
    decreasing in-degree, and where each node's result lands in their concatenation."""

    runs: list[Run]
    position: torch.Tensor  # (N,) column of each node in the concatenated runs


@dataclass
class EdgeBlocks:
    """What the fused inference kernel (:mod:`riemann.nn.fused`) reads, built once per
    graph (:func:`build_edge_blocks`): each node's incoming edges in blocks of
    ``fused.LANES`` slots (the last one padded with empty slots of envelope 0), and every
    per-slot input laid out block by block, so that the kernel reads a block in one go."""

    ptr: torch.Tensor  # (N + 1,) first block of each node
    src: torch.Tensor  # (blocks, LANES) source of each slot, the node itself in empty ones
    vec: torch.Tensor  # (blocks, 3, LANES) edge vectors (the kernel builds the frames)
    emb: torch.Tensor  # (blocks, radial_basis, LANES)
    envelope: torch.Tensor  # (blocks, LANES)


class SO2Convolution(nn.Module):
    """Edge-frame linear map from (K_in, C, E) coefficients (order-major) to the message.

    Order m only feeds order m; the +-m pair transforms like ``x_{-m} + i x_{+m}`` under
    rotations about the edge, so multiplying it by ``W1 + i W2`` is the most general
    equivariant map. Inputs are first scaled by per-edge radial weights, one per
    (m, l_in, channel) and shared by +-m (EquiformerV2). Inputs are either scalars
    (``l_in = 0``: only m = 0 is fed) or every degree up to ``lmax``. Output: ``gates``
    scalars (G, E) and the order-major message (K_out, C, E), only the m = 0 rows when
    ``l_in = 0``.
    """

    def __init__(self, l_in: int, gates: int, config: BackboneConfig):
        super().__init__()
        C, lmax = config.channels, config.max_degree
        if l_in not in (0, lmax):
            raise ValueError(f"SO2Convolution supports l_in = 0 or {lmax}, got {l_in}")
        counts = [l_in + 1] + [l_in - m + 1 for m in range(1, l_in + 1)]  # degrees per order
        self.chunks = (counts[0] * C, *(2 * n * C for n in counts[1:]))  # rows per order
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

    def radial_weights(self) -> tuple[torch.Tensor, ...]:
        """The radial MLP's (w1, b1, w2, b2, w3, b3); w3 and b3 have one row per tied
        (m >= 0, l, channel) entry, which ``radial_index`` expands to every input entry."""
        first, _, second, _, last = self.radial
        return first.weight, first.bias, second.weight, second.bias, last.weight, last.bias

    def blocks(self) -> tuple[torch.Tensor, ...]:
        """Each order's block matrix ``[[W1, -W2], [W2, W1]]`` (m = 1 .. l_in)."""
        return tuple(
            torch.cat([torch.cat([re, -im], 1), torch.cat([im, re], 1)], 0)
            for re, im in zip(self.w_re, self.w_im, strict=True)
        )

    def maps(self) -> ConvMaps:
        """What every run of edges shares, built once per layer call: the radial MLP's
        weights with its last layer expanded to one row per input entry, W0 and the
        blocks."""
        *hidden, w3, b3 = self.radial_weights()
        radial = (*hidden, w3[self.radial_index], b3[self.radial_index])
        return ConvMaps(radial, self.w0, self.blocks())


class ConvMaps(NamedTuple):
    """The weights of one :class:`SO2Convolution`, as plain tensors (:meth:`maps`)."""

    radial: tuple[torch.Tensor, ...]  # w1, b1, w2, b2 and the tied last layer w3, b3
    w0: torch.Tensor  # order 0: (gates + (lmax + 1) C, (l_in + 1) C)
    blocks: tuple[torch.Tensor, ...]  # orders m > 0: [[W1, -W2], [W2, W1]]

    def flat(self) -> tuple[torch.Tensor, ...]:
        """All the tensors, in the order :meth:`unflat` reads them."""
        return (*self.radial, self.w0, *self.blocks)

    @classmethod
    def unflat(cls, tensors: tuple[torch.Tensor, ...]) -> ConvMaps:
        return cls(tuple(tensors[:6]), tensors[6], tuple(tensors[7:]))


def so2_convolution(
    x: torch.Tensor, emb: torch.Tensor, maps: ConvMaps, gates: int, chunks: tuple[int, ...]
) -> tuple[torch.Tensor, torch.Tensor]:
    """:class:`SO2Convolution` applied: ``x`` (K_in, C, E) in the edge frame, ``emb``
    (E, radial_basis); ``chunks`` the rows of each order -> (gates (G, E), message)."""
    C, E = x.shape[1], x.shape[2]
    w1, b1, w2, b2, w3, b3 = maps.radial
    hidden = F.silu(F.linear(F.silu(F.linear(emb, w1, b1)), w2, b2))  # (E, radial_hidden)
    scale = torch.addmm(b3[:, None], w3, hidden.T)  # (K_in * C, E)
    xs = (x.reshape(-1, E) * scale).split(chunks, 0)
    y0 = maps.w0 @ xs[0]
    # [y_-; y_+] = [[W1, -W2], [W2, W1]] [x_-; x_+], i.e. (W1 + iW2)(x_- + ix_+).
    ys = [y0[gates:]] + [w @ xm for xm, w in zip(xs[1:], maps.blocks, strict=True)]
    return y0[:gates], torch.cat(ys, 0).view(-1, C, E)


@dataclass(frozen=True)
class AttentionSizes:
    """The static sizes of one layer's per-edge work; compiled code is specialised on them,
    so that layers of the same sizes share it."""

    channels: int
    heads: int
    gates: int
    l_in: int
    conv_chunks: tuple[int, ...]
    logit_scale: float


def edge_attention(
    x: torch.Tensor, q: torch.Tensor, src: torch.Tensor, frames: EdgeFrames,
    emb: torch.Tensor, envelope: torch.Tensor, maps: ConvMaps, sizes: AttentionSizes,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The per-edge work of one layer for a run of ``n`` destination nodes, ``k`` slots each.

    ``x`` (K_in * C, N_src) source features and ``q`` (K * C, n) queries, order-major
    coefficients and channels first; ``src`` (n * k,) indexes ``x``; ``frames``, ``emb``
    (n * k, radial_basis) and ``envelope`` (n, k) are the run's slots. Returns the
    attention-weighted sums of the messages (K * C, n) and of the gate scalars (G, n).
    Tensors and sizes only, so that ``torch.compile`` can take it alone (e3nn's irreps
    objects break dynamo's guards) and share it between layers.
    """
    n, k = envelope.shape
    C, H, G = sizes.channels, sizes.heads, sizes.gates
    x = x.index_select(1, src).view(-1, C, n * k)
    if sizes.l_in:
        x = frames.to_edge(x)
    gates, y = so2_convolution(x, emb, maps, G, sizes.conv_chunks)
    msg = frames.from_edge(y).view(-1, H, C // H, n, k)  # global frame
    logits = (msg * q.view(-1, H, C // H, n, 1)).sum((0, 2))  # (H, n, k)
    alpha = dense_neighbour_softmax(logits * sizes.logit_scale, envelope)
    total = (msg * alpha[:, None]).sum(-1).view(-1, n)
    gates = (gates.view(H, G // H, n, k) * alpha[:, None]).sum(-1).view(G, n)
    return total, gates


def _attend_run(
    attend: Callable, run: Run, sizes: AttentionSizes, x: torch.Tensor, q: torch.Tensor,
    *weights: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``attend`` (eager or compiled :func:`edge_attention`) on one run, with the tensors
    that need gradients as direct arguments: reentrant checkpointing only sees those, and
    it is the variant that keeps no per-edge intermediate: on torch 2.13 the paper preset's
    phi held 0.6 GB after its forward this way, 3.0 GB with the non-reentrant variant and
    6.1 GB without checkpointing (resident memory)."""
    return attend(x, q, run.src, run.frames, run.emb, run.envelope, ConvMaps.unflat(weights),
                  sizes)


@cache
def compiled_edge_attention() -> Callable:
    """:func:`edge_attention` through ``torch.compile`` (inductor): one compilation per
    :class:`AttentionSizes` and run shape, shared by all layers (the number of source
    nodes is marked dynamic by the caller; run widths that vary, in sparse clouds, become
    dynamic after their second value)."""
    return torch.compile(edge_attention)


class SO2AttentionLayer(nn.Module):
    """One equivariant graph-attention layer, ``irreps_node -> hidden``, via SO(2) maps.

    With ``recompute`` set (the config's, or :func:`set_recompute`), training keeps none of the
    per-edge intermediates of :func:`edge_attention` and recomputes them, one run at a time,
    in the backward pass: more time, and instead of about 9 kB per edge and layer at degree
    4, 8 channels (``riemann.bench``'s network table), one run's intermediates.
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
        self.sizes = AttentionSizes(
            C, self.heads, self.num_gates, self.l_in, self.conv.chunks,
            1 / math.sqrt(self.hidden.dim / self.heads),  # logit scale, as per_head_dot
        )
        self.compiled = False  # set_compiled
        self.register_buffer("to_coefficients", coefficient_index(C, lmax), persistent=False)
        self.register_buffer(
            "from_coefficients", torch.argsort(coefficient_index(C, lmax)), persistent=False
        )
        self.register_buffer("partner", frame_constants(lmax)[1], persistent=False)
        self.register_buffer("order", torch.tensor([m for _, m in order_major_layout(lmax)]),
                             persistent=False)

    def attend_in_runs(
        self, x: torch.Tensor, q: torch.Tensor, nbrs: Neighbourhood
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:func:`edge_attention` one run of nodes at a time (:class:`Neighbourhood`): the
        per-edge intermediates of a run stay in cache instead of streaming through memory,
        and with ``recompute`` only one run's are held at a time in the backward pass.
        Returns (K * C, N) message sums and (G, N) gate sums."""
        recompute = self.recompute and torch.is_grad_enabled()
        attend = compiled_edge_attention() if self.compiled else edge_attention
        maps = self.conv.maps()
        if self.compiled:  # one compilation for any number of source nodes
            torch._dynamo.mark_dynamic(x, 1)
        q = F.pad(q, (0, 1))  # padding nodes (index N) query with zeros
        totals, gate_totals = [], []
        for run in nbrs.runs:
            q_run = q.index_select(1, run.nodes)
            if recompute:  # every tensor that needs a gradient is a direct argument
                total, gates = checkpoint(_attend_run, attend, run, self.sizes, x, q_run,
                                          *maps.flat(), use_reentrant=True)
            else:
                total, gates = _attend_run(attend, run, self.sizes, x, q_run, *maps.flat())
            totals.append(total)
            gate_totals.append(gates)
        return (torch.cat(totals, 1).index_select(1, nbrs.position),
                torch.cat(gate_totals, 1).index_select(1, nbrs.position))

    def attend_fused(
        self, x: torch.Tensor, q: torch.Tensor, edges: EdgeBlocks
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The same sums through the fused kernel, from node-major ``x`` (N_src, K_in * C)
        and ``q`` (N, K * C): returns (N, K * C) and (N, G). Inference only."""
        return fused.so2_attention(
            x, q.contiguous(), edges.ptr, edges.src, edges.vec, edges.emb, edges.envelope,
            tuple(t.contiguous() for t in self.conv.radial_weights()), self.conv.radial_index,
            self.conv.w0.contiguous(), self.conv.blocks(), self.partner, self.order,
            channels=self.channels, heads=self.heads, gates=self.num_gates,
            lmax=self.hidden.lmax, l_in=self.l_in, logit_scale=self.sizes.logit_scale,
        )

    def forward(self, h: torch.Tensor, nbrs: Neighbourhood | EdgeBlocks) -> torch.Tensor:
        """``h`` (N, irreps_node.dim) -> (N, hidden.dim)."""
        C = self.channels
        x = h.index_select(1, self.to_coefficients[: h.shape[1]])
        q = self.query(h).index_select(1, self.to_coefficients)
        if isinstance(nbrs, EdgeBlocks):
            total, total_gates = self.attend_fused(x, q, nbrs)
        else:
            total, total_gates = (t.T for t in self.attend_in_runs(x.T.contiguous(), q.T, nbrs))
        coeffs = total.index_select(1, self.from_coefficients)  # e3nn layout of hidden
        summed = torch.cat([coeffs[:, :C], total_gates, coeffs[:, C:]], -1)  # pre-gate
        out = self.gate(self.norm(self.value(summed) + self.self_interaction(h)))
        return out + h if self.residual else out


@register_backbone("so2")
class SO2Backbone(LayerStack):
    """Stack of :class:`SO2AttentionLayer` with a linear read-out to ``irreps_out``."""

    layer_type = SO2AttentionLayer
    fused = True  # set_fused

    def forward_graph(self, features: torch.Tensor, graph: Graph) -> torch.Tensor:
        """Inference on the CPU goes through the fused kernel where it builds
        (:mod:`riemann.nn.fused`), training and other devices through the PyTorch path."""
        inference = not torch.is_grad_enabled() and features.device.type == "cpu"
        if self.fused and inference and fused.kernel() is not None:
            nbrs = build_edge_blocks(graph, self.radial_embedding)
        else:
            nbrs = build_neighbourhood(graph, self.radial_embedding, self.config.max_degree)
        h = self.embed(features)
        for layer in self.layers:
            h = layer(h, nbrs)
        return self.readout(h)


def build_neighbourhood(
    graph: Graph, radial_embedding: RadialEmbedding, max_degree: int
) -> Neighbourhood:
    """The runs of ``graph``'s nodes with each slot's source, frame (up to ``max_degree``)
    and radial basis.

    Nodes go in order of decreasing in-degree, in runs of about :func:`edges_per_run`
    slots at the largest degree; each run has as many slots per node as its own largest
    degree, so sparse clouds pay for little padding, and the last run is padded with empty nodes
    so that every run has the same number of nodes. Empty slots (their source is the node
    itself, or node 0 for padding nodes) lie along y at twice the radius: a proper frame,
    and an envelope and radial basis of exactly 0.
    """
    N = graph.num_nodes
    slots, src = graph.neighbour_table()  # filled from the left
    slots = F.pad(slots, (0, 0, 0, 1), value=-1)  # row N: a padding node
    src = F.pad(src, (0, 0, 0, 1))
    degree = (slots >= 0).sum(1)
    order = torch.argsort(degree[:N], descending=True, stable=True)
    size = max(1, min(edges_per_run(max_degree) // slots.shape[1], N))
    order = F.pad(order, (0, -N % size), value=N)
    runs = order.view(-1, size)
    widths = degree[runs].amax(1).clamp_min(1).tolist()
    run_slots = [slots[nodes, :k].flatten() for nodes, k in zip(runs, widths, strict=True)]
    vec, emb, envelope = _slot_geometry(graph, torch.cat(run_slots), radial_embedding)
    frames = EdgeFrames.from_vectors(vec, max_degree)
    lengths = [size * k for k in widths]
    return Neighbourhood(
        [Run(nodes, src[nodes, :k].flatten(), f, e, v.view(size, k))
         for nodes, k, f, e, v in zip(runs, widths, frames.split(lengths),
                                      emb.split(lengths), envelope.split(lengths),
                                      strict=True)],
        torch.argsort(order)[:N],
    )


def build_edge_blocks(graph: Graph, radial_embedding: RadialEmbedding) -> EdgeBlocks:
    """The graph's edges (already sorted by destination) in blocks per node, with each
    slot's source, edge vector, radial basis and envelope. Empty slots lie along y at twice
    the radius, as in :func:`build_neighbourhood`."""
    lanes = fused.LANES
    first = graph.first_edges()
    blocks = (torch.diff(first) + lanes - 1) // lanes
    ptr = F.pad(blocks.cumsum(0), (1, 0))
    nodes = torch.arange(graph.num_nodes, device=first.device)
    owner = torch.repeat_interleave(nodes, blocks * lanes)  # (slots,)
    edges = torch.arange(graph.dst.numel(), device=first.device)
    slot = ptr[graph.dst] * lanes + edges - first[graph.dst]
    src = owner.clone()
    src[slot] = graph.src
    edge_of_slot = torch.full_like(owner, -1)
    edge_of_slot[slot] = edges
    vec, emb, envelope = _slot_geometry(graph, edge_of_slot, radial_embedding)
    count = int(ptr[-1])

    def by_block(t: torch.Tensor) -> torch.Tensor:  # (rows, slots) -> (blocks, rows, LANES)
        return t.reshape(-1, count, lanes).transpose(0, 1).contiguous()

    return EdgeBlocks(ptr, src.view(count, lanes), by_block(vec.T), by_block(emb.T),
                      envelope.view(count, lanes))


def _slot_geometry(
    graph: Graph, edge_of_slot: torch.Tensor, radial_embedding: RadialEmbedding
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Vector, radial basis and envelope of each slot, ``edge_of_slot`` -1 for empty ones:
    those lie along y at twice the radius (a proper frame, a radial basis of exactly 0)
    and get envelope 0."""
    empty = graph.vec.new_tensor([[0.0, 2 * radial_embedding.radius, 0.0]])
    vec = torch.cat([graph.vec, empty])[edge_of_slot]  # slot -1: the last row
    emb, envelope = radial_embedding(vec.norm(dim=-1))
    return vec, emb, envelope * (edge_of_slot >= 0)


def set_fused(module: nn.Module, enabled: bool = True) -> None:
    """Use (the default) or not the fused inference kernel in every so2 backbone of
    ``module``: the paper preset's ``predict`` runs about 3x faster than on the PyTorch
    path on one thread and 4x on two, 0.7 to 0.8 s on this 2-core CPU (``python -m
    riemann.bench --sections fused``)."""
    for backbone in module.modules():
        if isinstance(backbone, SO2Backbone):
            backbone.fused = enabled


def set_compiled(module: nn.Module, enabled: bool = True) -> None:
    """Run the PyTorch path's per-edge work of every SO(2) layer of ``module`` through
    ``torch.compile`` (training, and inference where the fused kernel is off).

    The rotations and the attention then run as a few fused loops instead of dozens of
    tensor operations: that path's ``predict`` 1.6x faster at the paper preset
    (``python -m riemann.bench --sections compile``). Costs up to
    a minute of compilation on the first call (one per layer shape; inductor caches them
    on disk) and needs a C++ compiler at run time.
    """
    for layer in module.modules():
        if isinstance(layer, SO2AttentionLayer):
            layer.compiled = enabled


def set_recompute(module: nn.Module, enabled: bool = True) -> None:
    """Trade time for memory in every SO(2) layer of ``module`` (see SO2AttentionLayer)."""
    for layer in module.modules():
        if isinstance(layer, SO2AttentionLayer):
            layer.recompute = enabled
