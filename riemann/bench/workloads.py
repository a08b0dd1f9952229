"""What the benchmark runs: scenes, one layer, one network, one training step."""

from __future__ import annotations

import math
import time
from functools import cache

import torch
from e3nn import o3

from riemann.data.augment import ColorAugmentation
from riemann.data.datamodule import DemoDataset, collate_clouds
from riemann.data.synthetic import synthetic_demo
from riemann.nn import BackboneConfig, build_backbone, hidden_irreps, radius_graph, so2
from riemann.nn.layers import RadialEmbedding
from riemann.nn.so2 import Execution, SO2AttentionLayer, set_execution
from riemann.nn.tp import AttentionLayer
from riemann.policy import RiEMannPolicy
from riemann.policy.config import LossConfig

BACKBONES = ("tp", "so2")


INPUT_IRREPS, OUTPUT_IRREPS = "4x0e", "1x0e + 1x1e"


PRESETS = {"paper": "model/paper.yaml", "cpu": "model/cpu.yaml"}
TRAINING_PRESETS = {**PRESETS, "sim": "model/sim.yaml"}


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


class TrainingStep:
    """One training step of a preset's policy (so2 backbone) as ``riemann.fit`` runs it, in
    its phases: a sample drawn from a demonstration (pre-processing and augmentation, as
    :class:`DemoDataset` does every step), the loss under teacher forcing, the backward
    pass and the optimiser's step. ``fused`` picks the kernel or the PyTorch path; the
    weights are the same (seed 0) either way."""

    def __init__(self, preset: str, points: int, fused: bool):
        torch.manual_seed(0)
        self.policy = RiEMannPolicy.from_yaml(TRAINING_PRESETS[preset], {"backbone": "so2"})
        self.policy.train()
        set_execution(self.policy, fused=fused)
        demo = synthetic_demo(0, num_points=points, table_half_size=0.35)  # as scene(spacing=None)
        self.dataset = DemoDataset([demo], self.policy.config.preprocess, ColorAugmentation())
        self.loss = LossConfig()
        self.optimiser = torch.optim.Adam(self.policy.parameters(), lr=1e-3)

    def sample(self) -> dict:
        return collate_clouds([self.dataset[0]])

    def run(self) -> dict[str, float]:
        """Seconds of each phase of one step."""
        times = {}
        start = time.perf_counter()
        batch = self.sample()
        times["sample"] = time.perf_counter() - start
        start = time.perf_counter()
        total = self.policy.training_loss(batch, self.loss)["total"]
        times["forward"] = time.perf_counter() - start
        start = time.perf_counter()
        total.backward()
        times["backward"] = time.perf_counter() - start
        start = time.perf_counter()
        self.optimiser.step()
        self.optimiser.zero_grad(set_to_none=True)
        times["optimiser"] = time.perf_counter() - start
        return times
