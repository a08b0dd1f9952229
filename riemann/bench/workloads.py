"""What the benchmark runs: scenes, one layer, one network, one training step."""

from __future__ import annotations

import math
from functools import cache

import torch
from e3nn import o3

from riemann.data.synthetic import synthetic_demo
from riemann.nn import BackboneConfig, build_backbone, hidden_irreps, radius_graph, so2
from riemann.nn.layers import RadialEmbedding
from riemann.nn.so2 import Execution, SO2AttentionLayer, set_execution
from riemann.nn.tp import AttentionLayer
from riemann.policy import RiEMannPolicy, TeacherForcing, policy_loss

BACKBONES = ("tp", "so2")


INPUT_IRREPS, OUTPUT_IRREPS = "4x0e", "1x0e + 1x1e"


PRESETS = {"paper": "model/paper.yaml", "cpu": "model/cpu.yaml"}


@cache
def scene(points: int, seed: int = 0, spacing: float | None = 0.01):
    """A synthetic mug-on-table cloud of ``points`` points: (xyz, rgb) float32 arrays.

    With ``spacing``, the table is sized so that farthest-point samples lie about that
    far apart (what a network sees after the voxel grid); None gives the 0.7 m table of a
    raw camera scene.
    """
    half = 0.35 if spacing is None else 0.5 * spacing * math.sqrt(points) * 0.9
    demo = synthetic_demo(seed, num_points=points, table_half_size=half)
    return demo.xyz, demo.rgb, demo.pose


def network_step(backbone: str, degree: int, points: int, layers: int, forward_only=False):
    """A fwd(+bwd) closure of one network on a ~1 cm cloud, and its edge count."""
    torch.manual_seed(0)
    xyz, rgb, _ = scene(points)
    config = BackboneConfig(
        layers=layers, max_degree=degree, channels=8, heads=1, radius=0.07, max_neighbors=32
    )
    net = build_backbone(backbone, INPUT_IRREPS, OUTPUT_IRREPS, config)
    pos = torch.as_tensor(xyz)
    feats = torch.cat([torch.as_tensor(rgb), torch.ones(len(xyz), 1)], 1)
    graph = net.build_graph(pos, None)

    def step():
        if forward_only:
            with torch.no_grad():
                return net.forward_graph(feats, graph)
        net.zero_grad(set_to_none=True)
        net.forward_graph(feats, graph).square().sum().backward()

    return step, graph.src.numel()


def layer_step(backbone: str, points: int, degree: int, channels: int = 8):
    """Fwd+bwd closure of one hidden->hidden layer (what the 5x target is about)."""
    torch.manual_seed(0)
    xyz, _, _ = scene(points)
    config = BackboneConfig(max_degree=degree, channels=channels, radius=0.07, max_neighbors=32)
    graph = radius_graph(torch.as_tensor(xyz), config.radius, config.max_neighbors)
    hidden = hidden_irreps(channels, degree)
    h = torch.randn(graph.num_nodes, hidden.dim, requires_grad=True)
    embedding = RadialEmbedding(config.radius, config.radial_basis)
    if backbone == "tp":
        layer = AttentionLayer(hidden, config)
        sh = o3.spherical_harmonics(
            list(range(degree + 1)), graph.vec, normalize=True, normalization="component"
        )
        args = (graph, sh, *embedding(graph.length))
    else:
        layer = SO2AttentionLayer(hidden, config)
        run = Execution()
        args = (so2.build_neighbourhood(graph, embedding, degree, run.edges_per_run), run)

    def step():
        layer(h, *args).square().sum().backward()

    return step, layer, graph.src.numel()


def training_step(backbone: str, batch: int, points: int):
    """One paper-preset training step (ROI at the target, loss, backward) on ``batch`` scenes.

    so2 layers recompute their per-edge work in the backward pass (memory).
    """
    torch.manual_seed(0)
    policy = RiEMannPolicy.from_yaml(PRESETS["paper"], {"backbone": backbone}).train()
    set_execution(policy, recompute=True)
    clouds, poses = [], []
    for seed in range(batch):
        xyz, rgb, pose = scene(points, seed=seed, spacing=None)
        clouds.append(policy.preprocess(xyz, rgb))
        poses.append(torch.as_tensor(pose, dtype=torch.float32))
    xyz = [torch.as_tensor(c[0], dtype=torch.float32) for c in clouds]
    rgb = [torch.as_tensor(c[1], dtype=torch.float32) for c in clouds]
    target = torch.stack(poses)

    def step():
        policy.zero_grad(set_to_none=True)
        centre = target[:, :3, 3]  # teacher forcing, as in training
        out = policy(xyz, rgb, teacher=TeacherForcing.on(centre, pool=True))
        policy_loss(out, target)["total"].backward()

    return step
