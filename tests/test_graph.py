"""The capped radius graph: implementations agree, the cap and the radius hold; the radial
basis of its edge lengths."""

from __future__ import annotations

import math

import pytest
import torch
from e3nn.math import soft_one_hot_linspace

from riemann.nn import graph as graph_module
from riemann.nn.graph import Graph, radius_graph_grid, radius_graph_kdtree, radius_graph_torch
from riemann.nn.layers import RadialEmbedding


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


@pytest.mark.parametrize("max_neighbors", [4, 16, 1000])
def test_the_grid_search_gives_the_kdtrees_edges_nearest_first(max_neighbors, generator):
    assert graph_module._extension() is not None, "no C++ toolchain to build it"
    pos = torch.rand(3000, 3, generator=generator, dtype=torch.float64) * 0.3
    pos[:1000] *= torch.tensor([1.0, 1.0, 0.0], dtype=torch.float64)  # a table, a volume
    batch = torch.repeat_interleave(torch.arange(3), torch.tensor([1200, 1500, 300]))
    src, dst = radius_graph_grid(pos, 0.04, max_neighbors, batch)
    assert edge_set(src, dst) == edge_set(*radius_graph_kdtree(pos, 0.04, max_neighbors, batch))
    assert (dst[1:] >= dst[:-1]).all()
    d = (pos[src] - pos[dst]).norm(dim=-1)
    same = dst[1:] == dst[:-1]
    assert (d[1:][same] >= d[:-1][same]).all()  # each node's neighbours nearest first


def test_the_grid_search_breaks_ties_at_the_cap_by_index():
    # A point with eight neighbours at the same distance, three of them kept.
    corners = torch.tensor([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    shuffle = torch.tensor([0, 5, 2, 7, 1, 3, 8, 4, 6])
    pos = torch.cat([torch.zeros(1, 3), corners.double()])[shuffle]
    src, dst = radius_graph_grid(pos, 2.0, 3)
    assert src[dst == 0].tolist() == [1, 2, 3]


def test_a_grid_search_that_cannot_be_built_leaves_the_kdtree(monkeypatch, generator):
    from torch.utils import cpp_extension

    def fail(**kwargs):
        raise RuntimeError("no compiler here")

    pos = torch.rand(400, 3, generator=generator, dtype=torch.float64) * 0.2
    monkeypatch.setattr(cpp_extension, "load", fail)
    graph_module._extension.cache_clear()
    try:
        with pytest.warns(UserWarning, match="no compiler here"):
            src, dst = radius_graph_grid(pos, 0.05, 8)
    finally:
        graph_module._extension.cache_clear()
        monkeypatch.undo()
    assert edge_set(src, dst) == edge_set(*radius_graph_kdtree(pos, 0.05, 8))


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


def test_radial_embedding_is_e3nns_smooth_finite_basis():
    """The two bumps each length meets, scattered, against every bump at every length
    (e3nn, under the float32 default dtype that fixes its constant): values and gradients,
    at centres, at 0, at and beyond the radius."""
    radius, basis = 0.08, 8
    length = torch.cat(
        [
            torch.rand(2000, dtype=torch.float64) * 0.1,
            torch.arange(12, dtype=torch.float64) * radius / (basis + 1),
            torch.tensor([0.0, radius, 2 * radius], dtype=torch.float64),
        ]
    ).requires_grad_()
    reference = soft_one_hot_linspace(
        length, 0.0, radius, basis, basis="smooth_finite", cutoff=True
    ) * math.sqrt(basis)
    emb, envelope = RadialEmbedding(radius, basis)(length)
    torch.testing.assert_close(emb, reference, rtol=0, atol=1e-13)
    assert envelope[-2:].abs().max() < 1e-15 and emb[-2:].abs().max() == 0
    weight = torch.randn(reference.shape, dtype=torch.float64)
    expected = torch.autograd.grad((reference * weight).sum(), length)[0]
    got = torch.autograd.grad((emb * weight).sum(), length)[0]
    torch.testing.assert_close(got, expected, rtol=1e-10, atol=1e-10)
