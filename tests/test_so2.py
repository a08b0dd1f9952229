"""The SO(2)-reduced backbone: its rotation machinery against e3nn, and its equivariance."""

from __future__ import annotations

import pytest
import torch
from e3nn import o3

from riemann.nn import BackboneConfig, build_backbone, so2
from riemann.nn.graph import radius_graph
from riemann.nn.so2 import SO2AttentionLayer, coefficient_index, set_execution
from riemann.nn.so2 import layer as so2_layer
from riemann.nn.wigner import EdgeFrames, j_matrix, multiple_angles, order_major_layout
from riemann.policy import RiEMannPolicy


@pytest.fixture(autouse=True)
def float64():
    """e3nn's reference matrices are only exact when built in float64."""
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    yield
    torch.set_default_dtype(previous)


def _directions(n: int, seed: int = 0) -> torch.Tensor:
    """Random edge vectors plus the degenerate ones along +-y (the frame's polar axis)."""
    g = torch.Generator().manual_seed(seed)
    v = torch.randn(n, 3, generator=g) * torch.rand(n, 1, generator=g)
    return torch.cat([v, torch.tensor([[0.0, 0.3, 0.0], [0.0, -2.0, 0.0], [1e-9, 1.0, 0.0]])])


def test_multiple_angles_match_cos_sin():
    t = torch.linspace(-4, 4, 50)
    table = multiple_angles(torch.cos(t), torch.sin(t), 5)
    m = torch.arange(6)
    assert torch.allclose(table[:, :6], torch.cos(t[:, None] * m), atol=1e-12)
    assert torch.allclose(table[:, 6:], torch.sin(t[:, None] * m[1:]), atol=1e-12)


@pytest.mark.parametrize("l", range(6))
def test_j_matrix_conjugates_y_rotations_into_x_rotations(l):
    J = j_matrix(l, torch.float64, "cpu")
    b = torch.tensor(0.7)
    zero = torch.tensor(0.0)
    assert torch.allclose(
        o3.wigner_D(l, zero, b, zero), J @ o3.wigner_D(l, b, zero, zero) @ J.T, atol=1e-12
    )


def _frame_matrices(vec: torch.Tensor, lmax: int) -> torch.Tensor:
    """EdgeFrames.to_edge as one (E, K, K) matrix per edge, order-major on both sides."""
    K = (lmax + 1) ** 2
    basis = torch.eye(K)[:, :, None].expand(K, K, len(vec)).contiguous()  # channel c = e_c
    return EdgeFrames.from_vectors(vec, lmax).to_edge(basis).permute(2, 0, 1)


def _order_major(lmax: int) -> torch.Tensor:
    """Degree-major (e3nn) index of each order-major row."""
    return torch.tensor([l * l + l + m for l, m in order_major_layout(lmax)])


@pytest.mark.parametrize("lmax", [1, 2, 4, 6])
def test_edge_frames_agree_with_e3nn(lmax):
    vec = _directions(40)
    T = _frame_matrices(vec, lmax)
    K = (lmax + 1) ** 2
    assert torch.allclose(T @ T.transpose(1, 2), torch.eye(K).expand_as(T), atol=1e-12)
    # The edge direction (degree 1, e3nn's (x, y, z)) lands on the frame's y-axis.
    u = vec / vec.norm(dim=-1, keepdim=True)
    row = {lm: r for r, lm in enumerate(order_major_layout(lmax))}
    vector_rows = [row[1, m] for m in (-1, 0, 1)]
    x = torch.zeros(len(vec), K)
    x[:, vector_rows] = u
    expected = torch.zeros(len(vec), K)
    expected[:, row[1, 0]] = 1.0
    assert torch.allclose((T @ x[:, :, None]).squeeze(-1), expected, atol=1e-12)
    # Off the poles the frame is e3nn's own: angles_to_matrix(xyz_to_angles(u), gamma=0),
    # and a feature x enters it as D^T x.
    alpha, beta = o3.xyz_to_angles(vec[:40])
    D = o3.Irreps([(1, (l, 1)) for l in range(lmax + 1)]).D_from_angles(
        alpha, beta, torch.zeros_like(alpha)
    )
    P = _order_major(lmax)
    assert torch.allclose(T[:40], D.transpose(1, 2)[:, P][:, :, P], atol=1e-10)


def test_frames_turn_with_the_world():
    """Frames of turned edges differ from g's Wigner-D by a rotation about the edge (y):
    what equivariance rests on."""
    vec, lmax = _directions(30, seed=1), 4
    g = o3.rand_matrix()
    D_g = o3.Irreps([(1, (l, 1)) for l in range(lmax + 1)]).D_from_matrix(g)
    P = _order_major(lmax)
    residual = _frame_matrices(vec @ g.T, lmax) @ D_g[P][:, P] @ _frame_matrices(vec, lmax).mT
    layout = order_major_layout(lmax)
    couples = torch.tensor([[a == b or a == (b[0], -b[1]) for b in layout] for a in layout])
    assert residual[:, ~couples].abs().max() < 1e-10


def test_messages_of_order_zero_rotate_back_as_zero_padded_ones():
    lmax, C = 3, 2
    frames = EdgeFrames.from_vectors(_directions(15, seed=2), lmax)
    y = torch.zeros((lmax + 1) ** 2, C, 18)
    y[: lmax + 1] = torch.randn(lmax + 1, C, 18)
    assert torch.allclose(frames.from_edge(y[: lmax + 1]), frames.from_edge(y), atol=1e-12)
    assert torch.allclose(frames.from_edge(frames.to_edge(y)), y, atol=1e-12)


def test_rotations_written_out_for_torch_compile_match_the_eager_ones():
    """Under torch.compile the rotations run row by row over J's nonzeros; dynamo's eager
    backend runs that form without compiling C++."""
    lmax, C = 4, 3
    frames = EdgeFrames.from_vectors(_directions(20, seed=4), lmax)
    x = torch.randn((lmax + 1) ** 2, C, 23)
    to_edge = torch.compile(frames.to_edge, backend="eager", fullgraph=True)
    from_edge = torch.compile(frames.from_edge, backend="eager", fullgraph=True)
    torch.testing.assert_close(to_edge(x), frames.to_edge(x), rtol=0, atol=1e-12)
    torch.testing.assert_close(from_edge(x), frames.from_edge(x), rtol=0, atol=1e-12)
    m0 = x[: lmax + 1]
    torch.testing.assert_close(from_edge(m0), frames.from_edge(m0), rtol=0, atol=1e-12)


def _compiled_outputs(net, pos, feats, monkeypatch, backend):
    """The backbone's outputs with its per-edge work eager, then through torch.compile."""
    monkeypatch.setattr(
        so2_layer,
        "compiled_edge_attention",
        lambda: torch.compile(so2.edge_attention, backend=backend),
    )
    set_execution(net, fused=False)  # compile acts on the PyTorch path, also without gradients
    eager = net(pos, feats)
    set_execution(net, compiled=True)
    return eager, net(pos, feats)


def test_compiled_layers_give_the_eager_outputs_and_gradients(monkeypatch):
    config = BackboneConfig(layers=2, max_degree=3, channels=4, radius=0.4, max_neighbors=8)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
    pos, feats = torch.rand(40, 3), torch.randn(40, 4, requires_grad=True)
    outputs = _compiled_outputs(net, pos, feats, monkeypatch, backend="eager")
    torch.testing.assert_close(outputs[1], outputs[0], rtol=0, atol=1e-12)
    eager, compiled = (torch.autograd.grad(out.square().sum(), feats)[0] for out in outputs)
    torch.testing.assert_close(compiled, eager, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_inductor_compiled_layers_give_the_eager_outputs(monkeypatch):
    """The C++ that inductor generates for the per-edge work (about a minute to compile)."""
    torch.set_default_dtype(torch.float32)
    config = BackboneConfig(layers=2, max_degree=2, channels=4, radius=0.4, max_neighbors=8)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config)
    pos, feats = torch.rand(60, 3), torch.randn(60, 4)
    with torch.no_grad():
        eager, compiled = _compiled_outputs(net, pos, feats, monkeypatch, backend="inductor")
    torch.testing.assert_close(compiled, eager, rtol=1e-4, atol=1e-5)


def test_coefficient_index_is_a_permutation_to_order_major_channels_last():
    C, lmax = 3, 2
    index = coefficient_index(C, lmax)
    assert sorted(index.tolist()) == list(range(C * (lmax + 1) ** 2))
    irreps = o3.Irreps([(C, (l, 1)) for l in range(lmax + 1)])
    x = torch.randn(irreps.dim)
    blocks = [
        x[sl].view(C, 2 * ir.l + 1) for (_, ir), sl in zip(irreps, irreps.slices(), strict=True)
    ]
    degree_major = torch.cat([b.T for b in blocks])  # (K, C)
    assert torch.equal(x[index].view(-1, C), degree_major[_order_major(lmax)])


def _rigid_motions(count: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    for _ in range(count):
        yield o3.rand_matrix(), torch.randn(3, generator=g)


@pytest.mark.parametrize("fused", [False, True], ids=["pytorch", "fused"])
@pytest.mark.parametrize(("lmax", "heads"), [(1, 1), (2, 2), (3, 1), (4, 2)])
def test_so2_backbone_is_equivariant_in_float64(lmax, heads, fused):
    """Both paths, the PyTorch one and the fused kernel (riemann.nn.so2.kernel), in training
    mode (with gradients)."""
    torch.manual_seed(lmax)
    config = BackboneConfig(
        layers=3, max_degree=lmax, channels=4, heads=heads, radius=0.5, max_neighbors=10
    )
    irreps_out = o3.Irreps([(2, (l, 1)) for l in range(lmax + 1)])
    net = build_backbone("so2", "4x0e", irreps_out, config).double()
    set_execution(net, fused=fused)
    pos, feats = torch.rand(50, 3), torch.randn(50, 4)
    with torch.enable_grad():
        out = net(pos, feats)
        for (_, ir), sl in zip(irreps_out, irreps_out.slices(), strict=True):
            assert out[:, sl].abs().max() > 1e-3, f"degree {ir.l} output is identically zero"
        D_out = irreps_out.D_from_matrix
        for R, t in _rigid_motions(5, seed=lmax):
            moved = net(pos @ R.T + t, feats)
            assert (moved - out @ D_out(R).T).abs().max() < 1e-6


@pytest.mark.parametrize("fused", [False, True], ids=["pytorch", "fused"])
def test_so2_backbone_handles_batches_and_backward(fused):
    config = BackboneConfig(layers=2, max_degree=2, channels=4, radius=0.4, max_neighbors=8)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
    set_execution(net, fused=fused)
    pos = torch.rand(40, 3)
    pos[1] = pos[0] + torch.tensor([0.0, 0.1, 0.0])  # an edge along the polar axis
    batch = torch.arange(40) // 20
    feats = torch.randn(40, 4, requires_grad=True)
    out = net(pos, feats, batch)
    alone = net(pos[:20], feats[:20])
    assert torch.allclose(out[:20], alone, atol=1e-12)
    out.square().sum().backward()
    assert torch.isfinite(feats.grad).all()
    assert all(torch.isfinite(p.grad).all() for p in net.parameters() if p.grad is not None)


def test_recompute_gives_the_same_gradients():
    config = BackboneConfig(layers=2, max_degree=2, channels=4, radius=0.4, max_neighbors=8)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
    pos, feats = torch.rand(30, 3), torch.randn(30, 4)
    grads = []
    for enabled in (False, True):
        set_execution(net, fused=False, recompute=enabled)
        net.zero_grad()
        net(pos, feats).square().sum().backward()
        grads.append([p.grad.clone() for p in net.parameters() if p.grad is not None])
    assert all(torch.allclose(a, b, atol=1e-12) for a, b in zip(*grads, strict=True))


@pytest.mark.parametrize("recompute", [False, True])
def test_runs_of_nodes_give_the_same_outputs_and_gradients(recompute):
    config = BackboneConfig(layers=2, max_degree=2, channels=4, radius=0.4, max_neighbors=8)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
    torch.manual_seed(0)
    pos, feats = torch.rand(60, 3) * 1.2, torch.randn(60, 4)  # 1 to 8 neighbours
    results = []
    for edges_per_run in (10**6, 13):  # one run, then runs of about 36 slots
        set_execution(net, fused=False, recompute=recompute, edges_per_run=edges_per_run)
        net.zero_grad()
        out = net(pos, feats)
        out.square().sum().backward()
        results.append(
            [out.detach()] + [p.grad.clone() for p in net.parameters() if p.grad is not None]
        )
    graph = radius_graph(pos, config.radius, config.max_neighbors)
    runs = so2.build_neighbourhood(graph, net.radial_embedding, config.max_degree, 13).runs
    assert len(runs) > 5 and len({run.envelope.shape[1] for run in runs}) > 2
    degree = torch.bincount(graph.dst, minlength=60)
    assert degree.min() <= 2 and degree.max() == config.max_neighbors
    for a, b in zip(*results, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-12)


def test_so2_layer_rejects_other_irreps():
    config = BackboneConfig(max_degree=2, channels=4)
    with pytest.raises(ValueError, match="SO\\(2\\) layers take"):
        SO2AttentionLayer(o3.Irreps("4x0e + 2x1e"), config)


def test_policy_with_so2_backbone_is_equivariant():
    torch.manual_seed(0)
    policy = RiEMannPolicy.from_yaml("model/cpu.yaml", {"backbone": "so2"}).double().eval()
    assert type(policy.saliency).__name__ == "SO2Backbone"
    xyz, rgb = torch.rand(1, 200, 3) * 0.3, torch.rand(1, 200, 3)
    with torch.no_grad():
        pose = policy(xyz, rgb).pose[0]
        for R, t in _rigid_motions(5, seed=3):
            g = torch.eye(4)
            g[:3, :3], g[:3, 3] = R, t
            moved = policy(xyz @ R.T + t, rgb).pose[0]
            assert (moved - g @ pose).abs().max() < 1e-6
