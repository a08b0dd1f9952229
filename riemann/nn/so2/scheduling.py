"""Scheduling of the per-edge work: which edges are processed together, in what layout.

Two layouts of the same graph, built once per graph and shared by a network's layers:

* :class:`Neighbourhood` (the PyTorch path, with gradients): nodes in runs of decreasing
  in-degree whose incoming edges fill a dense table of k slots per node
  (:meth:`Graph.neighbour_table`), so the softmax over neighbours and the neighbour sum
  are reductions over the last axis and every step is one large operation over a run;
* :class:`EdgeBlocks` (the fused CPU kernel, inference): each node's edges in blocks of
  :data:`~riemann.nn.so2.kernel.LANES` slots, block-major, so a block's inputs are one
  contiguous read.

Empty slots lie along y at twice the radius: a proper frame, and a radial basis and an
envelope of exactly 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch.nn import functional as F

from riemann.nn.graph import Graph
from riemann.nn.layers import RadialEmbedding
from riemann.nn.so2.kernel import LANES
from riemann.nn.wigner import EdgeFrames


def edges_per_run(edges_at_degree_4: int, max_degree: int) -> int:
    """Slots per run at ``max_degree``: ``edges_at_degree_4`` scaled to the (max_degree +
    1)^2 coefficients per channel, so that a run's intermediates take the same bytes."""
    return edges_at_degree_4 * 25 // (max_degree + 1) ** 2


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
    """What the fused inference kernel (:mod:`riemann.nn.so2.kernel`) reads, built once per
    graph (:func:`build_edge_blocks`): each node's incoming edges in blocks of
    ``LANES`` slots (the last one padded with empty slots of envelope 0), and every
    per-slot input laid out block by block, so that the kernel reads a block in one go."""

    ptr: torch.Tensor  # (N + 1,) first block of each node
    src: torch.Tensor  # (blocks, LANES) source of each slot, the node itself in empty ones
    vec: torch.Tensor  # (blocks, 3, LANES) edge vectors (the kernel builds the frames)
    emb: torch.Tensor  # (blocks, radial_basis, LANES)
    envelope: torch.Tensor  # (blocks, LANES)


def build_neighbourhood(
    graph: Graph, radial_embedding: RadialEmbedding, max_degree: int, edges_at_degree_4: int
) -> Neighbourhood:
    """The runs of ``graph``'s nodes with each slot's source, frame (up to ``max_degree``)
    and radial basis.

    Nodes go in order of decreasing in-degree, in runs of about :func:`edges_per_run`
    slots (``edges_at_degree_4`` at degree 4) at the largest degree; each run has as many
    slots per node as its own largest degree, so sparse clouds pay for little padding, and
    the last run is padded with empty nodes so that every run has the same number of nodes.
    Empty slots (their source is the node itself, or node 0 for padding nodes) lie along y
    at twice the radius: a proper frame, and an envelope and radial basis of exactly 0.
    """
    N = graph.num_nodes
    slots, src = graph.neighbour_table()  # filled from the left
    slots = F.pad(slots, (0, 0, 0, 1), value=-1)  # row N: a padding node
    src = F.pad(src, (0, 0, 0, 1))
    degree = (slots >= 0).sum(1)
    order = torch.argsort(degree[:N], descending=True, stable=True)
    size = max(1, min(edges_per_run(edges_at_degree_4, max_degree) // slots.shape[1], N))
    order = F.pad(order, (0, -N % size), value=N)
    runs = order.view(-1, size)
    widths = degree[runs].amax(1).clamp_min(1).tolist()
    run_slots = [slots[nodes, :k].flatten() for nodes, k in zip(runs, widths, strict=True)]
    vec, emb, envelope = _slot_geometry(graph, torch.cat(run_slots), radial_embedding)
    frames = EdgeFrames.from_vectors(vec, max_degree)
    lengths = [size * k for k in widths]
    return Neighbourhood(
        [
            Run(nodes, src[nodes, :k].flatten(), f, e, v.view(size, k))
            for nodes, k, f, e, v in zip(
                runs,
                widths,
                frames.split(lengths),
                emb.split(lengths),
                envelope.split(lengths),
                strict=True,
            )
        ],
        torch.argsort(order)[:N],
    )


def build_edge_blocks(graph: Graph, radial_embedding: RadialEmbedding) -> EdgeBlocks:
    """The graph's edges (already sorted by destination) in blocks per node, with each
    slot's source, edge vector, radial basis and envelope. Empty slots lie along y at twice
    the radius, as in :func:`build_neighbourhood`."""
    lanes = LANES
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

    return EdgeBlocks(
        ptr, src.view(count, lanes), by_block(vec.T), by_block(emb.T), envelope.view(count, lanes)
    )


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
