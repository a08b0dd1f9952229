"""The fused C++ kernel of the SO(2) attention layers (``csrc/so2_attention.cpp``).

The PyTorch path of :func:`riemann.nn.so2.layer.edge_attention` runs each step (gather,
rotations, radial scaling, SO(2) maps, attention) as a tensor operation over a run of
edges, so every step streams its operands through memory. The kernel does all of them for
one node's incoming edges while they stay in cache, and splits nodes between threads.
Its backward pass (:class:`FusedAttention`) keeps nothing per edge: it recomputes each
block of edges' messages and runs the same steps in reverse, so training through it holds
a few numbers per node and head instead of the PyTorch path's intermediates.

It is built on first use (:mod:`riemann.native`: about 40 s, then cached). Where it cannot
be built, the layers keep the PyTorch path and a warning says why;
``Execution(fused=False)`` (:mod:`riemann.nn.so2.execution`) keeps a backbone off it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import torch
from torch.autograd.function import once_differentiable

from riemann import native
from riemann.nn.wigner import frame_constants

if TYPE_CHECKING:
    from riemann.nn.so2.scheduling import EdgeBlocks

SOURCE = Path(__file__).with_name("csrc") / "so2_attention.cpp"
LANES = 16  # slots per block of edges in the kernel


@cache
def kernel() -> ModuleType | None:
    """The compiled extension, or None (with a warning) where it cannot be built."""
    return native.load(
        "riemann_so2_attention",
        SOURCE,
        "the fused SO(2) kernel",
        "the so2 layers use the PyTorch path",
        ("-ffp-contract=fast",),
    )


@cache
def _sparse_j(lmax: int, dtype: torch.dtype) -> tuple[torch.Tensor, ...]:
    """CSR (row pointers, columns, values) of ``J`` and of ``J^T`` (order-major)."""
    J = frame_constants(lmax)[0]
    out = []
    for m in (J, J.T):
        rows, cols = torch.nonzero(m, as_tuple=True)
        ptr = torch.zeros(m.shape[0] + 1, dtype=torch.long)
        ptr[1:] = torch.bincount(rows, minlength=m.shape[0]).cumsum(0)
        out += [ptr, cols.contiguous(), m[rows, cols].to(dtype)]
    return tuple(out)


@dataclass(frozen=True)
class LayerConstants:
    """What the kernel reads of a layer besides its weights: the radial MLP's row of each
    input entry, each order-major row's (l, -m) partner and signed order, and the sizes."""

    radial_row: torch.Tensor
    partner: torch.Tensor
    order: torch.Tensor
    channels: int
    heads: int
    gates: int
    lmax: int
    l_in: int
    logit_scale: float


def _inputs(
    module: ModuleType,
    constants: LayerConstants,
    edges: EdgeBlocks,
    x: torch.Tensor,
    q: torch.Tensor,
    emb: torch.Tensor,
    weights: tuple[torch.Tensor, ...],
):
    """The kernel's checked view of one layer call (``LayerInputs``)."""
    c = constants
    weights = [w.contiguous() for w in weights]
    return module.LayerInputs(
        x.contiguous(),
        q.contiguous(),
        edges.ptr,
        edges.src,
        edges.vec,
        emb.contiguous(),
        edges.envelope,
        weights[:6],
        c.radial_row,
        weights[6],
        weights[7:],
        c.partner,
        c.order,
        *_sparse_j(c.lmax, x.dtype),
        c.channels,
        c.heads,
        c.gates,
        c.lmax,
        c.l_in,
        c.logit_scale,
    )


class FusedAttention(torch.autograd.Function):
    """:func:`so2_attention` with its gradients, computed by the kernel: of the source
    features, the queries, the radial basis and every weight (the edge vectors, plain
    geometry, get none: :class:`SO2Backbone` keeps a graph whose vectors need gradients on
    the PyTorch path). The forward pass saves, besides its inputs and outputs, each
    head's peak logit and normaliser and the pooled order-0 inputs (H ((l_in + 1) C + 2)
    numbers per node): no memory per edge."""

    @staticmethod
    def forward(ctx, constants, edges, x, q, emb, *weights):
        module = _loaded()
        total, gates, softmax, pooled = module.forward(
            _inputs(module, constants, edges, x, q, emb, weights)
        )
        ctx.constants, ctx.edges = constants, edges
        # The radial basis is the graph's (ctx.edges), unless it is an input of its own.
        ctx.save_for_backward(
            x, q, emb if emb.requires_grad else None, *weights, total, softmax, pooled
        )
        return total, gates

    @staticmethod
    @once_differentiable
    def backward(ctx, d_total, d_gates):
        x, q, emb, *weights, total, softmax, pooled = ctx.saved_tensors
        module = _loaded()
        emb = ctx.edges.emb if emb is None else emb
        inputs = _inputs(module, ctx.constants, ctx.edges, x, q, emb, tuple(weights))
        d_x, d_q, d_emb, *d_weights = module.backward(
            inputs,
            d_total.contiguous(),
            d_gates.contiguous(),
            total,
            softmax,
            pooled,
            ctx.needs_input_grad[4],
        )
        grads = (d_x, d_q, d_emb, *d_weights)
        return (
            None,
            None,
            *(g if need else None for g, need in zip(grads, ctx.needs_input_grad[2:], strict=True)),
        )


def _loaded() -> ModuleType:
    module = kernel()
    if module is None:
        raise RuntimeError("the fused SO(2) kernel is not available (see riemann.nn.so2.kernel)")
    return module


def so2_attention(
    x: torch.Tensor,
    q: torch.Tensor,
    edges: EdgeBlocks,
    weights: tuple[torch.Tensor, ...],
    constants: LayerConstants,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One layer's attention sums for every node, as
    :func:`riemann.nn.so2.layer.edge_attention` gives them, with gradients: ``x`` (N_src,
    K_in C) and ``q`` (N, K C) in order-major (coefficient, channel) layout, each node's
    edges in blocks of :data:`LANES` slots (:class:`~riemann.nn.so2.scheduling.EdgeBlocks`),
    ``weights`` the SO(2) convolution's radial MLP (w1, b1, w2, b2 and its tied last layer
    w3, b3), W0 and the blocks of each order m > 0. Returns (N, K C) message sums and
    (N, G) gate sums."""
    if edges.vec.requires_grad:
        raise ValueError("the fused SO(2) kernel gives no gradients of the edge vectors")
    return FusedAttention.apply(constants, edges, x, q, edges.emb, *weights)
