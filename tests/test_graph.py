"""The capped radius graph: implementations agree, the cap and the radius hold."""

from __future__ import annotations

import pytest
import torch

from riemann.nn import graph as graph_module
from riemann.nn.graph import Graph, radius_graph_kdtree, radius_graph_torch


def edge_set(src, dst):
    return set(zip(src.tolist(), dst.tolist(), strict=True))


@pytest.mark.parametrize("max_neighbors", [4, 16, 1000])
def test_kdtree_and_torch_paths_give_the_same_edges(max_neighbors, generator):
    pos = torch.rand(500, 3, generator=generator, dtype=torch.float64) * 0.3
    batch = torch.repeat_interleave(torch.arange(3), torch.tensor([200, 250, 50]))
    a = radius_graph_kdtree(pos, 0.05, max_neighbors, batch)
    b = radius_graph_torch(pos, 0.05, max_neighbors, batch, block=128)
    assert edge_set(*a) == edge_set(*b)
    assert len(a[0]) > 0


def test_cap_radius_no_self_loops_no_cross_cloud_edges(generator):
    pos = torch.rand(400, 3, generator=generator, dtype=torch.float64) * 0.2
    batch = torch.repeat_interleave(torch.arange(2), torch.tensor([150, 250]))
    src, dst = radius_graph_kdtree(pos, 0.06, 8, batch)
    assert (src != dst).all()
    assert (batch[src] == batch[dst]).all()
    assert ((pos[src] - pos[dst]).norm(dim=-1) <= 0.06).all()
    assert torch.bincount(dst, minlength=400).max() <= 8
    # The kept neighbours are the nearest ones: no dropped point is closer than a kept one.
    d = torch.cdist(pos, pos)
    d[batch[:, None] != batch[None]] = float("inf")
    d.fill_diagonal_(float("inf"))
    for i in range(0, 400, 37):
        kept = d[i, src[dst == i]]
        if len(kept) == 8:
            others = d[i][~torch.isin(torch.arange(400), src[dst == i])]
            assert others.min() >= kept.max()


@pytest.mark.skipif(graph_module.torch_cluster is None, reason="torch-cluster not installed")
def test_torch_cluster_agrees_with_kdtree(generator):  # pragma: no cover - optional kernel
    pos = torch.rand(300, 3, generator=generator) * 0.3
    batch = torch.zeros(300, dtype=torch.long)
    a = graph_module._radius_graph_cluster(pos, 0.05, 12, batch)
    b = radius_graph_kdtree(pos, 0.05, 12, batch)
    assert edge_set(*a) == edge_set(*b)


def test_edges_are_sorted_by_destination_and_runs_cover_them(generator):
    pos = torch.rand(300, 3, generator=generator, dtype=torch.float64) * 0.3
    src, dst = radius_graph_kdtree(pos, 0.05, 12)
    shuffle = torch.randperm(len(src), generator=generator)
    graph = Graph.from_edges(pos, src[shuffle], dst[shuffle])
    assert (graph.dst[1:] >= graph.dst[:-1]).all()
    assert edge_set(graph.src, graph.dst) == edge_set(src, dst)
    runs = graph.node_chunks(100)
    assert runs[0][:3:2] == (0, 0) and runs[-1][1::2] == (300, len(src))
    for (n0, n1, e0, e1), following in zip(runs, runs[1:] + [None], strict=True):
        assert ((graph.dst[e0:e1] >= n0) & (graph.dst[e0:e1] < n1)).all()  # whole nodes
        assert e1 - e0 <= 100 + 12  # about the requested size: at most one node over
        if following is not None:
            assert following[0] == n1 and following[2] == e1
