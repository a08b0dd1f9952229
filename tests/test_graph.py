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


def test_edges_are_sorted_by_destination_and_fill_the_neighbour_table(generator):
    pos = torch.rand(300, 3, generator=generator, dtype=torch.float64) * 0.3
    src, dst = radius_graph_kdtree(pos, 0.05, 12)
    shuffle = torch.randperm(len(src), generator=generator)
    graph = Graph.from_edges(pos, src[shuffle], dst[shuffle])
    assert (graph.dst[1:] >= graph.dst[:-1]).all()
    assert edge_set(graph.src, graph.dst) == edge_set(src, dst)
    slots, table_src = graph.neighbour_table()
    degree = torch.bincount(graph.dst, minlength=300)
    assert slots.shape == (300, int(degree.max())) and degree.min() < degree.max()
    filled, centre = slots >= 0, torch.arange(300)[:, None].expand_as(slots)
    assert torch.equal(filled.sum(1), degree)  # each node's edges, then empty slots
    assert torch.equal(torch.sort(slots[filled]).values, torch.arange(len(src)))
    assert torch.equal(graph.dst[slots[filled]], centre[filled])
    assert torch.equal(table_src[filled], graph.src[slots[filled]])
    assert torch.equal(table_src[~filled], centre[~filled])
