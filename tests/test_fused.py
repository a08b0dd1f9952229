"""The fused inference kernel of the so2 backbone against its PyTorch path."""

from __future__ import annotations

import os
import time

import pytest
import torch
from e3nn import o3

from riemann.nn import BackboneConfig, build_backbone, so2
from riemann.nn.graph import radius_graph
from riemann.nn.so2 import kernel as fused
from riemann.nn.so2 import set_execution

pytestmark = pytest.mark.skipif(fused.kernel() is None, reason="no C++ toolchain to build it")


def _sparse_cloud(seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """In-degrees 0 to 40 at radius 0.35: a cluster (several blocks of edges per node), a
    chain of points 0.3 apart (one or two neighbours) and two isolated points."""
    g = torch.Generator().manual_seed(seed)
    cluster = torch.rand(50, 3, generator=g, dtype=torch.float64) * 0.3
    chain = torch.zeros(8, 3, dtype=torch.float64)
    chain[:, 0] = 1.0 + 0.3 * torch.arange(8)
    alone = torch.tensor([[5.0, 5.0, 5.0], [-5.0, 5.0, 5.0]], dtype=torch.float64)
    pos = torch.cat([cluster, chain, alone])
    return pos, torch.randn(len(pos), 4, generator=g, dtype=torch.float64)


def _both_paths(net: torch.nn.Module, pos: torch.Tensor, feats: torch.Tensor):
    with torch.no_grad():
        set_execution(net, fused=False)
        reference = net(pos, feats)
        set_execution(net, fused=True)
        return reference, net(pos, feats)


@pytest.mark.parametrize(("lmax", "heads"), [(0, 1), (1, 1), (2, 2), (3, 1), (4, 2)])
def test_fused_kernel_gives_the_pytorch_outputs_in_float64(lmax, heads):
    torch.manual_seed(lmax)
    config = BackboneConfig(
        layers=3, max_degree=lmax, channels=4, heads=heads, radius=0.35, max_neighbors=40
    )
    irreps_out = o3.Irreps([(2, (l, 1)) for l in range(lmax + 1)])
    net = build_backbone("so2", "4x0e", irreps_out, config).double()
    pos, feats = _sparse_cloud()
    degree = torch.bincount(radius_graph(pos, 0.35, 40).dst, minlength=len(pos))
    assert degree.min() == 0 and degree.max() > 2 * fused.LANES and (degree == 1).any()
    reference, out = _both_paths(net, pos, feats)
    assert reference.abs().max() > 1e-2
    torch.testing.assert_close(out, reference, rtol=0, atol=1e-12)


def test_fused_kernel_matches_in_float32():
    torch.manual_seed(0)
    config = BackboneConfig(layers=2, max_degree=3, channels=8, radius=0.35, max_neighbors=32)
    net = build_backbone("so2", "4x0e", "2x0e + 2x1e", config)
    pos, feats = (t.float() for t in _sparse_cloud())
    reference, out = _both_paths(net, pos, feats)
    torch.testing.assert_close(out, reference, rtol=1e-4, atol=1e-5)


def test_fused_kernel_serves_inference_only(monkeypatch):
    config = BackboneConfig(layers=1, max_degree=2, channels=4, radius=0.35, max_neighbors=8)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
    pos, feats = _sparse_cloud()
    calls = []
    original = fused.so2_attention

    def counted(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(fused, "so2_attention", counted)
    net(pos, feats).sum().backward()  # training: the PyTorch path, which has gradients
    assert not calls
    with torch.no_grad():
        net(pos, feats)
    assert calls


def test_a_kernel_that_cannot_be_built_leaves_the_pytorch_path(monkeypatch):
    from torch.utils import cpp_extension

    def fail(**kwargs):
        raise RuntimeError("no compiler here")

    config = BackboneConfig(layers=1, max_degree=2, channels=4, radius=0.35, max_neighbors=8)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
    pos, feats = _sparse_cloud()
    with torch.no_grad():
        expected = net(pos, feats)
        monkeypatch.setattr(cpp_extension, "load", fail)
        fused.kernel.cache_clear()
        try:
            with pytest.warns(UserWarning, match="no compiler here"):
                assert fused.kernel() is None
            torch.testing.assert_close(net(pos, feats), expected, rtol=0, atol=1e-12)
        finally:
            fused.kernel.cache_clear()
            monkeypatch.undo()
    assert fused.kernel() is not None


def test_kernel_names_the_argument_it_rejects():
    config = BackboneConfig(layers=1, max_degree=1, channels=4, radius=0.35, max_neighbors=8)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
    pos, feats = _sparse_cloud()
    layer = net.layers[0]
    edges = so2.build_edge_blocks(radius_graph(pos, 0.35, 8), net.radial_embedding)
    x = net.embed(feats).detach()
    q = layer.query(x).index_select(1, layer.to_coefficients).detach()
    with torch.no_grad():
        with pytest.raises(RuntimeError, match="q must be Double, got Float"):
            layer.attend_fused(x, q.float(), edges)
        with pytest.raises(RuntimeError, match=r"q must be \(60, 16\), got \[59, 16\]"):
            layer.attend_fused(x, q[1:], edges)
        with pytest.raises(RuntimeError, match="x must be"):
            layer.attend_fused(x[:, :2].contiguous(), q, edges)


def test_a_lock_left_by_a_killed_build_is_cleared(tmp_path):
    assert not fused.clear_stale_lock(tmp_path)
    lock = tmp_path / "lock"
    lock.touch()
    assert not fused.clear_stale_lock(tmp_path) and lock.exists()  # a build in progress
    old = time.time() - 3600
    os.utime(lock, (old, old))
    assert fused.clear_stale_lock(tmp_path) and not lock.exists()
