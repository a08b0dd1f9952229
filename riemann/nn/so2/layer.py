"""The so2 attention layer and backbone: eSCN / EquiformerV2-style graph attention.

Each layer rotates the source features into the edge frame
(:class:`~riemann.nn.wigner.EdgeFrames`, built once per graph and shared by the layers),
applies the SO(2) convolution (:mod:`riemann.nn.so2.convolution`) and rotates the message
back. Attention, norm, gate and residual follow :mod:`riemann.nn.tp`, with one saving: the
message itself serves as the key (the query is a learned linear map of the centre, so
``<W_q h, W_k m> = <W_k^T W_q h, m>`` loses nothing) and the value map is applied after
the neighbour sum (a linear map commutes with it), so no per-edge key/value products.

On the CPU the per-edge work runs through the fused kernel (:mod:`riemann.nn.so2.kernel`,
forward and backward) on :class:`~riemann.nn.so2.scheduling.EdgeBlocks`; elsewhere, or
where the kernel is off, in runs of nodes (:class:`~riemann.nn.so2.scheduling.
Neighbourhood`) of PyTorch operations. The backbone's
:class:`~riemann.nn.so2.execution.Execution` says which, and how.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import torch
from e3nn import o3
from torch import nn
from torch.nn import functional as F
from torch.utils.checkpoint import checkpoint

from riemann.nn.backbone import BackboneConfig, LayerStack, hidden_irreps, register_backbone
from riemann.nn.graph import Graph
from riemann.nn.layers import (
    EquivariantRMSNorm,
    dense_neighbour_softmax,
    gated_activation,
    linear_matrix,
)
from riemann.nn.so2 import kernel
from riemann.nn.so2.convolution import ConvMaps, SO2Convolution, coefficient_index, so2_convolution
from riemann.nn.so2.execution import Execution
from riemann.nn.so2.scheduling import (
    EdgeBlocks,
    Neighbourhood,
    Run,
    build_edge_blocks,
    build_neighbourhood,
)
from riemann.nn.wigner import EdgeFrames, frame_constants, order_major_layout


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
    x: torch.Tensor,
    q: torch.Tensor,
    src: torch.Tensor,
    frames: EdgeFrames,
    emb: torch.Tensor,
    envelope: torch.Tensor,
    maps: ConvMaps,
    sizes: AttentionSizes,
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
    attend: Callable,
    run: Run,
    sizes: AttentionSizes,
    x: torch.Tensor,
    q: torch.Tensor,
    *weights: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``attend`` (eager or compiled :func:`edge_attention`) on one run, with the tensors
    that need gradients as direct arguments: reentrant checkpointing only sees those, and
    it is the variant that keeps no per-edge intermediate: on torch 2.13 the paper preset's
    phi held 0.6 GB after its forward this way, 3.0 GB with the non-reentrant variant and
    6.1 GB without checkpointing (resident memory)."""
    return attend(x, q, run.src, run.frames, run.emb, run.envelope, ConvMaps.unflat(weights), sizes)


@cache
def compiled_edge_attention() -> Callable:
    """:func:`edge_attention` through ``torch.compile`` (inductor): one compilation per
    :class:`AttentionSizes` and run shape, shared by all layers (the number of source
    nodes is marked dynamic by the caller; run widths that vary, in sparse clouds, become
    dynamic after their second value)."""
    return torch.compile(edge_attention)


class SO2AttentionLayer(nn.Module):
    """One equivariant graph-attention layer, ``irreps_node -> hidden``, via SO(2) maps.

    How it runs (runs of nodes or the fused kernel, compiled, recomputed) is the
    backbone's :class:`Execution`, passed to :meth:`forward`.
    """

    def __init__(self, irreps_node: o3.Irreps, config: BackboneConfig):
        super().__init__()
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
            C,
            self.heads,
            self.num_gates,
            self.l_in,
            self.conv.chunks,
            1 / math.sqrt(self.hidden.dim / self.heads),  # logit scale, as per_head_dot
        )
        self.register_buffer("to_coefficients", coefficient_index(C, lmax), persistent=False)
        self.register_buffer(
            "from_coefficients", torch.argsort(coefficient_index(C, lmax)), persistent=False
        )
        self.register_buffer("partner", frame_constants(lmax)[1], persistent=False)
        self.register_buffer(
            "order", torch.tensor([m for _, m in order_major_layout(lmax)]), persistent=False
        )

    def attend_in_runs(
        self, x: torch.Tensor, q: torch.Tensor, nbrs: Neighbourhood, execution: Execution
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """:func:`edge_attention` one run of nodes at a time (:class:`Neighbourhood`): the
        per-edge intermediates of a run stay in cache instead of streaming through memory,
        and with ``recompute`` only one run's are held at a time in the backward pass.
        Returns (K * C, N) message sums and (G, N) gate sums."""
        recompute = execution.recompute and torch.is_grad_enabled()
        attend = compiled_edge_attention() if execution.compiled else edge_attention
        maps = self.conv.maps()
        if execution.compiled:  # one compilation for any number of source nodes
            torch._dynamo.mark_dynamic(x, 1)
        q = F.pad(q, (0, 1))  # padding nodes (index N) query with zeros
        totals, gate_totals = [], []
        for run in nbrs.runs:
            q_run = q.index_select(1, run.nodes)
            if recompute:  # every tensor that needs a gradient is a direct argument
                total, gates = checkpoint(
                    _attend_run, attend, run, self.sizes, x, q_run, *maps.flat(), use_reentrant=True
                )
            else:
                total, gates = _attend_run(attend, run, self.sizes, x, q_run, *maps.flat())
            totals.append(total)
            gate_totals.append(gates)
        return (
            torch.cat(totals, 1).index_select(1, nbrs.position),
            torch.cat(gate_totals, 1).index_select(1, nbrs.position),
        )

    def attend_fused(
        self, x: torch.Tensor, q: torch.Tensor, edges: EdgeBlocks
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The same sums through the fused kernel, from node-major ``x`` (N_src, K_in * C)
        and ``q`` (N, K * C): returns (N, K * C) and (N, G), with gradients."""
        conv, sizes = self.conv, self.sizes
        constants = kernel.LayerConstants(
            conv.radial_index,
            self.partner,
            self.order,
            sizes.channels,
            sizes.heads,
            sizes.gates,
            self.hidden.lmax,
            sizes.l_in,
            sizes.logit_scale,
        )
        weights = (*conv.radial_weights(), conv.w0, *conv.blocks())
        return kernel.so2_attention(x, q, edges, weights, constants)

    def forward(
        self, h: torch.Tensor, nbrs: Neighbourhood | EdgeBlocks, execution: Execution
    ) -> torch.Tensor:
        """``h`` (N, irreps_node.dim) -> (N, hidden.dim)."""
        C = self.channels
        x = h.index_select(1, self.to_coefficients[: h.shape[1]])
        q = h @ linear_matrix(self.query).index_select(1, self.to_coefficients)
        if isinstance(nbrs, EdgeBlocks):
            total, total_gates = self.attend_fused(x, q, nbrs)
        else:
            total, total_gates = (
                t.T for t in self.attend_in_runs(x.T.contiguous(), q.T, nbrs, execution)
            )
        coeffs = total.index_select(1, self.from_coefficients)  # e3nn layout of hidden
        summed = torch.cat([coeffs[:, :C], total_gates, coeffs[:, C:]], -1)  # pre-gate
        mixed = summed @ linear_matrix(self.value) + h @ linear_matrix(self.self_interaction)
        out = self.gate(self.norm(mixed))
        return out + h if self.residual else out


@register_backbone("so2")
class SO2Backbone(LayerStack):
    """Stack of :class:`SO2AttentionLayer` with a linear read-out to ``irreps_out``."""

    layer_type = SO2AttentionLayer

    def __init__(self, irreps_in, irreps_out, config: BackboneConfig):
        super().__init__(irreps_in, irreps_out, config)
        self.execution = Execution()  # set_execution

    def forward_graph(self, features: torch.Tensor, graph: Graph) -> torch.Tensor:
        """On the CPU, training and inference go through the fused kernel where it builds
        (:mod:`riemann.nn.so2.kernel`) unless ``execution.fused`` is off; other devices,
        and graphs whose edge vectors need gradients, through the PyTorch path."""
        run = self.execution
        on_cpu = features.device.type == "cpu" and not graph.vec.requires_grad
        if run.fused and on_cpu and kernel.kernel() is not None:
            nbrs = build_edge_blocks(graph, self.radial_embedding)
        else:
            nbrs = build_neighbourhood(
                graph, self.radial_embedding, self.config.max_degree, run.edges_per_run
            )
        h = self.embed(features)
        for layer in self.layers:
            h = layer(h, nbrs, run)
        return self.readout(h)


def set_execution(module: nn.Module, **changes) -> None:
    """Change the :class:`Execution` of every so2 backbone of ``module``, e.g.
    ``set_execution(policy, fused=False)`` or ``set_execution(policy, recompute=True)``."""
    for backbone in module.modules():
        if isinstance(backbone, SO2Backbone):
            backbone.execution = dataclasses.replace(backbone.execution, **changes)
