"""The SO(2)-reduced backbone: its rotation machinery against e3nn, and its equivariance."""

from __future__ import annotations

import pytest
import torch
from e3nn import o3

from riemann.model import RiEMannPolicy
from riemann.nn import BackboneConfig, build_backbone, so2
from riemann.nn.graph import radius_graph
from riemann.nn.so2 import SO2AttentionLayer, coefficient_index, set_recompute
from riemann.nn.wigner import (
    edge_frame_wigner,
    edge_rotation,
    j_matrix,
    multiple_angles,
    order_major_layout,
)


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


@pytest.mark.parametrize("lmax", [1, 2, 4, 6])
def test_edge_frames_agree_with_e3nn(lmax):
    vec = _directions(40)
    frames = edge_frame_wigner(vec, lmax)
    R = frames[1]  # degree 1 is the rotation itself, e3nn's basis being (x, y, z)
    u = vec / vec.norm(dim=-1, keepdim=True)
    assert torch.allclose(R @ torch.tensor([0.0, 1.0, 0.0]), u, atol=1e-12)
    assert torch.allclose(R.transpose(1, 2) @ R, torch.eye(3).expand_as(R), atol=1e-12)
    assert torch.allclose(torch.det(R), torch.ones(len(R)), atol=1e-12)
    # e3nn's D_from_matrix goes through Euler angles, ill-conditioned next to the poles:
    # compare off them and exactly on them (the last vector is 1e-9 off the axis).
    for l, D in enumerate(frames):
        assert torch.allclose(D[:-1], o3.Irrep(l, 1).D_from_matrix(R[:-1]), atol=1e-10), l
    # Off the poles the frame is e3nn's own: angles_to_matrix(xyz_to_angles(u), gamma=0).
    alpha, beta = o3.xyz_to_angles(vec[:40])
    D_ref = o3.Irreps([(1, (l, 1)) for l in range(lmax + 1)]).D_from_angles(
        alpha, beta, torch.zeros_like(alpha)
    )
    for e in range(40):
        assert torch.allclose(torch.block_diag(*[D[e] for D in frames]), D_ref[e], atol=1e-10)


def test_frames_turn_with_the_world():
    """D(g R_e) = D(g) D(R_e) up to a rotation about the edge: what equivariance rests on."""
    vec, lmax = _directions(30, seed=1), 4
    g = o3.rand_matrix()
    before, after = edge_frame_wigner(vec, lmax), edge_frame_wigner(vec @ g.T, lmax)
    for l in range(1, lmax + 1):
        residual = before[l].transpose(1, 2) @ o3.Irrep(l, 1).D_from_matrix(g).T @ after[l]
        # A rotation about y only mixes order m with -m.
        m = torch.arange(-l, l + 1)
        couples = (m[:, None].abs() == m[None, :].abs()).expand_as(residual)
        assert residual[~couples].abs().max() < 1e-10


def test_edge_rotation_is_the_order_major_block_diagonal():
    vec, lmax = _directions(20, seed=2), 3
    frames, rotation = edge_frame_wigner(vec, lmax), edge_rotation(vec, lmax)
    x = torch.randn(len(vec), (lmax + 1) ** 2, 2)
    y = rotation @ x
    for row, (l, m) in enumerate(order_major_layout(lmax)):
        expected = torch.einsum("ei,eic->ec", frames[l][:, :, l + m], x[:, l * l : (l + 1) ** 2])
        assert torch.allclose(y[:, row], expected, atol=1e-12)
    assert torch.allclose(rotation.transpose(1, 2) @ y, x, atol=1e-12)


def test_coefficient_index_is_a_permutation_to_channels_last():
    C, lmax = 3, 2
    index = coefficient_index(C, lmax)
    assert sorted(index.tolist()) == list(range(C * (lmax + 1) ** 2))
    irreps = o3.Irreps([(C, (l, 1)) for l in range(lmax + 1)])
    x = torch.randn(irreps.dim)
    blocks = [
        x[sl].view(C, 2 * ir.l + 1) for (_, ir), sl in zip(irreps, irreps.slices(), strict=True)
    ]
    expected = torch.cat([b.T for b in blocks])  # (K, C)
    assert torch.equal(x[index].view(-1, C), expected)


def _rigid_motions(count: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    for _ in range(count):
        yield o3.rand_matrix(), torch.randn(3, generator=g)


@pytest.mark.parametrize(("lmax", "heads"), [(1, 1), (2, 2), (3, 1), (4, 2)])
def test_so2_backbone_is_equivariant_in_float64(lmax, heads):
    torch.manual_seed(lmax)
    config = BackboneConfig(
        layers=3, max_degree=lmax, channels=4, heads=heads, radius=0.5, max_neighbors=10
    )
    irreps_out = o3.Irreps([(2, (l, 1)) for l in range(lmax + 1)])
    net = build_backbone("so2", "4x0e", irreps_out, config).double()
    pos, feats = torch.rand(50, 3), torch.randn(50, 4)
    out = net(pos, feats)
    for (_, ir), sl in zip(irreps_out, irreps_out.slices(), strict=True):
        assert out[:, sl].abs().max() > 1e-3, f"degree {ir.l} output is identically zero"
    D_out = irreps_out.D_from_matrix
    for R, t in _rigid_motions(5, seed=lmax):
        moved = net(pos @ R.T + t, feats)
        assert (moved - out @ D_out(R).T).abs().max() < 1e-6


def test_so2_backbone_handles_batches_and_backward():
    config = BackboneConfig(layers=2, max_degree=2, channels=4, radius=0.4, max_neighbors=8)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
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
        set_recompute(net, enabled)
        net.zero_grad()
        net(pos, feats).square().sum().backward()
        grads.append([p.grad.clone() for p in net.parameters() if p.grad is not None])
    assert all(torch.allclose(a, b, atol=1e-12) for a, b in zip(*grads, strict=True))


@pytest.mark.parametrize("recompute", [False, True])
def test_runs_of_nodes_give_the_same_outputs_and_gradients(monkeypatch, recompute):
    config = BackboneConfig(layers=2, max_degree=2, channels=4, radius=0.4, max_neighbors=8,
                            recompute=recompute)
    net = build_backbone("so2", "4x0e", "1x0e + 1x1e", config).double()
    pos, feats = torch.rand(60, 3), torch.randn(60, 4)
    results = []
    for edges_per_chunk in (10**6, 37):  # one run, then runs of about 37 edges
        monkeypatch.setattr(so2, "EDGES_PER_CHUNK", edges_per_chunk)
        net.zero_grad()
        out = net(pos, feats)
        out.square().sum().backward()
        results.append([out.detach()] + [p.grad.clone() for p in net.parameters()
                                         if p.grad is not None])
    graph = radius_graph(pos, config.radius, config.max_neighbors)
    assert len(graph.node_chunks(37)) > 5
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
