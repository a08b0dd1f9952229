"""Radius graphs with a cap on neighbours per point.

The edge set is "the ``max_neighbors`` nearest other points within ``radius``, in the same
cloud". It depends on distances only, so it is invariant under rigid motions. Four
implementations give the same set: torch-cluster (when installed), a grid search in C++
(``csrc/radius_graph.cpp``, the CPU default: ties at the cap to the lower index), scipy's
cKDTree (where that cannot be built) and a blocked brute-force search in PyTorch (any
device).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import ModuleType

import numpy as np
import torch
from scipy.spatial import cKDTree

from riemann import native

try:  # optional compiled kernel; no wheel on PyPI, so it is never required
    import torch_cluster
except ImportError:  # pragma: no cover - depends on the machine
    torch_cluster = None


@dataclass
class Graph:
    """Directed edges ``src -> dst`` (messages flow from a neighbour to the centre point),
    sorted by ``dst``: each node's incoming edges are one contiguous run."""

    src: torch.Tensor  # (E,) long
    dst: torch.Tensor  # (E,) long, non-decreasing
    vec: torch.Tensor  # (E, 3) pos[src] - pos[dst]
    length: torch.Tensor  # (E,)
    num_nodes: int

    @classmethod
    def from_edges(cls, pos: torch.Tensor, src: torch.Tensor, dst: torch.Tensor) -> Graph:
        if dst.numel() > 1 and not bool((dst[1:] >= dst[:-1]).all()):
            order = torch.argsort(dst, stable=True)
            src, dst = src[order], dst[order]
        vec = pos[src] - pos[dst]
        return cls(src, dst, vec, vec.norm(dim=-1), pos.shape[0])

    def first_edges(self) -> torch.Tensor:
        """(N + 1,): ``[first_edges[n], first_edges[n + 1])`` are the edges into node n."""
        nodes = torch.arange(self.num_nodes + 1, device=self.dst.device)
        return torch.searchsorted(self.dst, nodes)

    def neighbour_table(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Incoming edges as a dense (N, k) table, ``k`` the largest in-degree (at least 1).

        Returns ``slots`` (N, k): the edge index of each slot, -1 where a node has fewer
        than ``k`` neighbours, and ``src`` (N, k): each slot's source, the node itself in
        empty slots. With capped neighbours nearly every slot is filled, and neighbour sums
        and softmaxes become plain reductions over the last axis.
        """
        ptr = self.first_edges()
        k = max(int(torch.diff(ptr).max()) if self.num_nodes else 0, 1)
        rank = torch.arange(self.dst.numel(), device=self.dst.device) - ptr[self.dst]
        where = self.dst * k + rank
        slots = torch.full((self.num_nodes * k,), -1, dtype=torch.long, device=self.dst.device)
        slots[where] = torch.arange(self.dst.numel(), device=self.dst.device)
        src = torch.arange(self.num_nodes, device=self.dst.device).repeat_interleave(k)
        src[where] = self.src
        return slots.view(-1, k), src.view(-1, k)


def _check(pos: torch.Tensor, batch: torch.Tensor | None) -> torch.Tensor:
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"pos must have shape (N, 3), got {tuple(pos.shape)}")
    if batch is None:
        return torch.zeros(pos.shape[0], dtype=torch.long, device=pos.device)
    if batch.shape != pos.shape[:1]:
        raise ValueError(f"batch must have shape ({pos.shape[0]},), got {tuple(batch.shape)}")
    return batch


@cache
def _extension() -> ModuleType | None:
    return native.load(
        "riemann_radius_graph",
        Path(__file__).with_name("csrc") / "radius_graph.cpp",
        "the radius graph search",
        "radius graphs use scipy's cKDTree",
        ("-ffp-contract=off",),  # the squared distances of cKDTree, to the last bit
        headers=("grid.h",),
    )


def _per_cloud(search, pos: torch.Tensor, batch: torch.Tensor | None):
    """``(src, dst)`` over each cloud of ``batch`` of ``search(xyz)``, which takes one
    cloud's float64 coordinates and gives its edges in that cloud's own indices."""
    batch = _check(pos, batch)
    xyz = pos.detach().cpu().double().numpy()
    b = batch.cpu().numpy()
    one = not len(b) or b.min() == b.max()
    clouds = [np.arange(len(b))] if one else [np.flatnonzero(b == c) for c in np.unique(b)]
    srcs, dsts = [], []
    for idx in clouds:
        src, dst = search(xyz[idx])
        srcs.append(idx[src])
        dsts.append(idx[dst])
    src = torch.from_numpy(np.concatenate(srcs)).to(pos.device)
    dst = torch.from_numpy(np.concatenate(dsts)).to(pos.device)
    return src, dst


def radius_graph_grid(
    pos: torch.Tensor, radius: float, max_neighbors: int, batch: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(src, dst)`` of the capped radius graph through the C++ grid search, per cloud
    (:func:`radius_graph_kdtree` where it cannot be built)."""
    module = _extension()
    if module is None:
        return radius_graph_kdtree(pos, radius, max_neighbors, batch)

    def search(xyz):
        src, dst = module.radius_graph(torch.from_numpy(xyz), radius, max_neighbors)
        return src.numpy(), dst.numpy()

    return _per_cloud(search, pos, batch)


def radius_graph_kdtree(
    pos: torch.Tensor, radius: float, max_neighbors: int, batch: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(src, dst)`` of the capped radius graph through scipy's cKDTree, per cloud."""

    def search(xyz):
        k = min(max_neighbors + 1, len(xyz))
        dist, nbr = cKDTree(xyz).query(
            xyz, k=k, distance_upper_bound=radius, workers=torch.get_num_threads()
        )
        dist, nbr = dist.reshape(len(xyz), k), nbr.reshape(len(xyz), k)
        centre = np.broadcast_to(np.arange(len(xyz))[:, None], nbr.shape)
        keep = np.isfinite(dist) & (nbr != centre) & (dist <= radius)
        # The k-th slot may hold the centre itself or an extra neighbour: cap per centre.
        keep &= np.cumsum(keep, axis=1) <= max_neighbors
        return nbr[keep], centre[keep]

    return _per_cloud(search, pos, batch)


def radius_graph_torch(
    pos: torch.Tensor,
    radius: float,
    max_neighbors: int,
    batch: torch.Tensor | None = None,
    block: int = 2048,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(src, dst)`` of the capped radius graph by blocked brute force (GPU friendly)."""
    batch = _check(pos, batch)
    p = pos.detach()
    srcs, dsts = [], []
    for start in range(0, p.shape[0], block):
        q = p[start : start + block]
        d = torch.cdist(q.double(), p.double())
        d[batch[start : start + block, None] != batch[None, :]] = float("inf")
        rows = torch.arange(q.shape[0], device=p.device)
        d[rows, rows + start] = float("inf")
        k = min(max_neighbors, p.shape[0])
        dist, nbr = d.topk(k, dim=1, largest=False)
        keep = dist <= radius
        srcs.append(nbr[keep])
        dsts.append((rows[:, None] + start).expand_as(nbr)[keep])
    return torch.cat(srcs), torch.cat(dsts)


def radius_graph(
    pos: torch.Tensor, radius: float, max_neighbors: int, batch: torch.Tensor | None = None
) -> Graph:
    """The capped radius graph of ``pos`` (N, 3), clouds separated by ``batch`` (N,).

    Uses torch-cluster when installed, the PyTorch search on GPUs, the C++ grid search
    on CPUs.
    """
    if torch_cluster is not None:
        src, dst = _radius_graph_cluster(pos, radius, max_neighbors, batch)
    elif pos.is_cuda:
        src, dst = radius_graph_torch(pos, radius, max_neighbors, batch)
    else:
        src, dst = radius_graph_grid(pos, radius, max_neighbors, batch)
    return Graph.from_edges(pos, src, dst)


def _radius_graph_cluster(pos, radius, max_neighbors, batch):  # pragma: no cover
    """torch-cluster's k-NN (nearest first), then the radius filter: the same edge set."""
    batch = _check(pos, batch)
    dst, src = torch_cluster.knn(pos, pos, max_neighbors + 1, batch, batch)
    d = (pos[src] - pos[dst]).norm(dim=-1)
    keep = (src != dst) & (d <= radius)
    src, dst = src[keep], dst[keep]
    # knn may return the centre plus max_neighbors others: keep the nearest max_neighbors.
    order = torch.argsort(d[keep])
    order = order[torch.argsort(dst[order], stable=True)]
    src, dst = src[order], dst[order]
    first = torch.searchsorted(dst, dst, right=False)
    rank = torch.arange(dst.numel(), device=dst.device) - first
    keep = rank < max_neighbors
    return src[keep], dst[keep]
