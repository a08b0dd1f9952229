"""The fused kernel of the so2 backbone, forward and backward, against its PyTorch path."""

from __future__ import annotations

import copy
import os
import time

import pytest
import torch
from e3nn import o3

from riemann import native
from riemann.data.synthetic import synthetic_demo
from riemann.nn import BackboneConfig, build_backbone, so2
from riemann.nn.graph import radius_graph
from riemann.nn.layers import RadialEmbedding
from riemann.nn.so2 import kernel as fused
from riemann.nn.so2 import layer as so2_layer
from riemann.nn.so2 import set_execution
from riemann.policy import RiEMannPolicy, TeacherForcing, policy_loss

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


def _three_layers(lmax: int, heads: int) -> torch.nn.Module:
    """A float64 so2 network of degree ``lmax`` with outputs of every degree up to it."""
    torch.manual_seed(lmax)
    config = BackboneConfig(
        layers=3, max_degree=lmax, channels=4, heads=heads, radius=0.35, max_neighbors=40
    )
    irreps_out = o3.Irreps([(2, (l, 1)) for l in range(lmax + 1)])
    return build_backbone("so2", "4x0e", irreps_out, config).double()


def _both_paths(net: torch.nn.Module, pos: torch.Tensor, feats: torch.Tensor):
    with torch.no_grad():
        set_execution(net, fused=False)
        reference = net(pos, feats)
        set_execution(net, fused=True)
        return reference, net(pos, feats)


@pytest.mark.parametrize(("lmax", "heads"), [(0, 1), (1, 1), (2, 2), (3, 1), (4, 2)])
def test_fused_kernel_gives_the_pytorch_outputs_in_float64(lmax, heads):
    net = _three_layers(lmax, heads)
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


def _polar_cloud(seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """A few points in a cluster, with pairs lying along +-y (the frames' polar axis),
    exactly and within 1e-9."""
    g = torch.Generator().manual_seed(seed)
    cluster = torch.rand(9, 3, generator=g, dtype=torch.float64) * 0.3
    up = cluster[:3] + torch.tensor([[0.0, 0.2, 0.0], [1e-9, -0.15, 0.0], [0.0, 0.1, -1e-9]])
    pos = torch.cat([cluster, up])
    return pos, torch.randn(len(pos), 4, generator=g, dtype=torch.float64)


def _layer_inputs(lmax: int, heads: int, l_in: int, seed: int = 0):
    """One layer, its edge blocks, and inputs (x, q, emb, *weights) that need gradients."""
    torch.manual_seed(seed)
    config = BackboneConfig(
        max_degree=lmax, channels=4, heads=heads, radius=0.35, max_neighbors=16, radial_hidden=6
    )
    hidden = so2_layer.hidden_irreps(4, lmax)
    layer = so2.SO2AttentionLayer("4x0e" if l_in == 0 else hidden, config).double()
    pos, _ = _polar_cloud(seed)
    graph = radius_graph(pos, config.radius, config.max_neighbors)
    edges = so2.build_edge_blocks(graph, RadialEmbedding(config.radius, config.radial_basis))
    k_in = (lmax + 1) ** 2 if l_in else 1
    x = torch.randn(len(pos), k_in * 4, dtype=torch.float64)
    q = torch.randn(len(pos), (lmax + 1) ** 2 * 4, dtype=torch.float64)
    weights = (*layer.conv.radial_weights(), layer.conv.w0, *layer.conv.blocks())
    inputs = [t.detach().clone().requires_grad_() for t in (x, q, edges.emb, *weights)]
    return layer, edges, inputs


@pytest.mark.parametrize(
    ("lmax", "heads", "l_in"),
    [(0, 1, 0), (1, 1, 0), (1, 1, 1), (2, 2, 2), (3, 1, 0), (3, 1, 3), (4, 2, 4)],
)
def test_fused_backward_passes_gradcheck_in_float64(lmax, heads, l_in):
    """Every degree the presets use, scalar and full inputs, with gates (lmax > 0) and
    without (lmax = 0), on a graph with edges along the poles of the frames."""
    layer, edges, inputs = _layer_inputs(lmax, heads, l_in)
    constants = fused.LayerConstants(
        layer.conv.radial_index,
        layer.partner,
        layer.order,
        4,
        heads,
        layer.num_gates,
        lmax,
        l_in,
        layer.sizes.logit_scale,
    )
    assert (layer.num_gates > 0) == (lmax > 0)
    polar = edges.vec[:, [0, 2]].norm(dim=1) < 1e-6
    assert (polar & (edges.envelope > 0)).sum() >= 2  # edges along y (not just empty slots)

    def attention(*tensors):
        return fused.FusedAttention.apply(constants, edges, *tensors)

    assert torch.autograd.gradcheck(attention, inputs, eps=1e-6, atol=1e-7, rtol=1e-5)


def _training_gradients(net, pos, feats, fused_kernel: bool) -> list[torch.Tensor]:
    set_execution(net, fused=fused_kernel)
    net.zero_grad()
    feats = feats.detach().clone().requires_grad_()
    out = net(pos, feats)
    weight = torch.randn(out.shape, generator=torch.Generator().manual_seed(1), dtype=out.dtype)
    (out * weight).sum().backward()
    return [out.detach(), feats.grad] + [
        p.grad.clone() for p in net.parameters() if p.grad is not None
    ]


@pytest.mark.parametrize(("lmax", "heads"), [(0, 1), (2, 2), (4, 1)])
def test_training_through_the_kernel_gives_the_pytorch_gradients_in_float64(lmax, heads):
    net = _three_layers(lmax, heads)
    pos, feats = _sparse_cloud()
    reference = _training_gradients(net, pos, feats, fused_kernel=False)
    kernel = _training_gradients(net, pos, feats, fused_kernel=True)
    assert len(kernel) == len(reference) > 10
    for a, b in zip(kernel, reference, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)


def _policy_step_gradients(policy, xyz, rgb, target, fused_kernel: bool) -> torch.Tensor:
    """All parameter gradients of one training step, concatenated (float64)."""
    dtype = next(policy.parameters()).dtype
    set_execution(policy, fused=fused_kernel)
    policy.zero_grad()
    teacher = TeacherForcing.on(target[:, :3, 3].to(dtype), pool=True)
    out = policy([xyz.to(dtype)], [rgb.to(dtype)], teacher=teacher)
    policy_loss(out, target.to(dtype))["total"].backward()
    return torch.cat([p.grad.double().flatten() for p in policy.parameters() if p.grad is not None])


def test_a_policy_step_through_the_kernel_gives_the_pytorch_gradients_in_float32():
    """The sim preset's three networks, its loss and teacher forcing, on a synthetic scene:
    the whole gradient within 1e-5 of the PyTorch path's (relative, in norm), and within
    2e-5 of the float64 gradient (here 6.9e-6; the PyTorch path's float32 rounding leaves
    1.6e-6, most of the difference in the radial MLP of psi2's scalar-input layer)."""
    torch.manual_seed(0)
    policy = RiEMannPolicy.from_yaml("model/sim.yaml").train()
    demo = synthetic_demo(0, num_points=2000, table_half_size=0.2)
    cloud = policy.preprocess(demo.xyz, demo.rgb)
    xyz, rgb = (torch.as_tensor(a, dtype=torch.float32) for a in cloud)
    target = torch.as_tensor(demo.pose, dtype=torch.float32)[None]
    exact = _policy_step_gradients(copy.deepcopy(policy).double(), xyz, rgb, target, False)
    pytorch = _policy_step_gradients(policy, xyz, rgb, target, fused_kernel=False)
    kernel = _policy_step_gradients(policy, xyz, rgb, target, fused_kernel=True)
    assert len(kernel) == len(pytorch) > 10_000
    assert (kernel - pytorch).norm() / pytorch.norm() < 1e-5
    assert (kernel - exact).norm() / exact.norm() < 2e-5


def test_the_fused_backward_keeps_nothing_per_edge():
    """What the autograd graph of a layer saves: on the PyTorch path a message (K C
    numbers) per edge, through the kernel per-node tensors only."""
    config = BackboneConfig(layers=1, max_degree=2, channels=4, radius=0.35, max_neighbors=40)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
    pos, feats = _sparse_cloud()
    edges = radius_graph(pos, 0.35, 40).dst.numel()
    assert edges > 10 * len(pos)
    largest = {}
    for fused_kernel in (False, True):
        set_execution(net, fused=fused_kernel)
        sizes: list[int] = []

        def pack(t: torch.Tensor, sizes=sizes) -> torch.Tensor:
            sizes.append(t.numel())
            return t

        with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
            net(pos, feats.requires_grad_()).sum()
        largest[fused_kernel] = max(sizes)
    width = 9 * 4  # K C at degree 2, 4 channels
    assert largest[False] >= edges * width
    assert largest[True] <= len(pos) * 2 * width  # and edges > 10 len(pos)


def test_training_runs_through_the_kernel(monkeypatch):
    config = BackboneConfig(layers=1, max_degree=2, channels=4, radius=0.35, max_neighbors=8)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
    pos, feats = _sparse_cloud()
    calls = []
    original = fused.FusedAttention.backward

    def counted(*args):
        calls.append(1)
        return original(*args)

    monkeypatch.setattr(fused.FusedAttention, "backward", staticmethod(counted))
    net(pos, feats).sum().backward()
    assert calls
    set_execution(net, fused=False)
    calls.clear()
    net(pos, feats).sum().backward()
    assert not calls


def test_edge_vectors_that_need_gradients_keep_the_pytorch_path():
    config = BackboneConfig(layers=1, max_degree=2, channels=4, radius=0.35, max_neighbors=8)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
    pos, feats = _sparse_cloud()
    pos.requires_grad_()
    net(pos, feats).sum().backward()
    assert pos.grad is not None and pos.grad.abs().max() > 0
    layer = net.layers[0]
    edges = so2.build_edge_blocks(radius_graph(pos, 0.35, 8), net.radial_embedding)
    x = net.embed(feats)
    with pytest.raises(ValueError, match="no gradients of the edge vectors"):
        layer.attend_fused(x, layer.query(x).index_select(1, layer.to_coefficients), edges)


@pytest.mark.parametrize("training", [False, True], ids=["inference", "training"])
def test_a_kernel_that_cannot_be_built_leaves_the_pytorch_path(monkeypatch, training):
    from torch.utils import cpp_extension

    def fail(**kwargs):
        raise RuntimeError("no compiler here")

    config = BackboneConfig(layers=1, max_degree=2, channels=4, radius=0.35, max_neighbors=8)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
    pos, feats = _sparse_cloud()
    with torch.set_grad_enabled(training):
        expected = _training_gradients(net, pos, feats, True) if training else net(pos, feats)
        monkeypatch.setattr(cpp_extension, "load", fail)
        fused.kernel.cache_clear()
        try:
            with pytest.warns(UserWarning, match="no compiler here"):
                assert fused.kernel() is None
            got = _training_gradients(net, pos, feats, True) if training else net(pos, feats)
            for a, b in zip(got, expected, strict=True):
                torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)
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
    assert not native.clear_stale_lock(tmp_path)
    lock = tmp_path / "lock"
    lock.touch()
    assert not native.clear_stale_lock(tmp_path) and lock.exists()  # a build in progress
    old = time.time() - 3600
    os.utime(lock, (old, old))
    assert native.clear_stale_lock(tmp_path) and not lock.exists()
