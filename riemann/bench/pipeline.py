"""The benchmark's sections on the training pipeline: a training step phase by phase,
and what data loading and pre-processing cost around the networks."""

from __future__ import annotations

import statistics
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

from riemann.bench.memory import probe_memory
from riemann.bench.report import Report
from riemann.bench.timing import measure
from riemann.bench.workloads import (
    PRESETS,
    TrainingStep,
    scene,
)
from riemann.data import sampling
from riemann.data.augment import ColorAugmentation
from riemann.data.batch import as_point_batch
from riemann.data.datamodule import DemoDataset
from riemann.data.demo import read_demo, write_demo
from riemann.data.pointcloud import crop_to_cube, farthest_point_indices, voxel_downsample
from riemann.data.synthetic import synthetic_demo
from riemann.nn import radius_graph, so2
from riemann.nn.graph import radius_graph_kdtree
from riemann.nn.layers import RadialEmbedding
from riemann.nn.wigner import EdgeFrames
from riemann.policy import RiEMannPolicy
from riemann.policy.model import region_of_interest


def bench_training(report: Report, args) -> None:
    """A training step per preset (so2), phase by phase, through the fused kernel and the
    PyTorch path in turn (interleaved), and each one's peak memory in a fresh process."""
    phases = ("sample", "forward", "backward", "optimiser")
    report.add(
        f"## Training step per preset (so2 backbone, batch 1, a synthetic {args.scene_points}"
        "-point scene on a 0.7 m table): median ms, fused kernel against the PyTorch path, "
        "interleaved",
        "",
        "`sample`: drawing a training sample (pre-processing and augmentation, as the data "
        "module does every step); `forward`: the loss under teacher forcing; `backward`; "
        "`optimiser`: Adam's step. Peak: the RSS rise of one step in a fresh process.",
        "",
    )
    rows = []
    for preset in args.train_presets:
        steps = {k: TrainingStep(preset, args.scene_points, k) for k in (True, False)}
        for step in steps.values():  # warm-up: the kernel's build, the allocator
            step.run()
        times = {k: {p: [] for p in phases} for k in steps}
        for _ in range(args.train_repeats):
            for kernel_on, step in steps.items():
                for phase, seconds in step.run().items():
                    times[kernel_on][phase].append(seconds)
        median = {
            k: {p: statistics.median(t) for p, t in by_phase.items()}
            for k, by_phase in times.items()
        }
        nodes = len(steps[True].sample()["xyz"][0])
        for kernel_on in (True, False):
            probe = probe_memory(
                {
                    "kind": "training",
                    "preset": preset,
                    "points": args.scene_points,
                    "fused": kernel_on,
                    "threads": args.threads,
                }
            )
            peak = f"{probe['peak_mb']:.0f}" if "peak_mb" in probe else probe["error"]
            m = median[kernel_on]
            rows.append(
                [
                    preset,
                    "fused" if kernel_on else "pytorch",
                    str(nodes),
                    *(f"{m[p] * 1e3:.0f}" for p in phases),
                    f"{sum(m.values()) * 1e3:.0f}",
                    peak,
                ]
            )
        fast, slow = median[True], median[False]
        rows.append(
            [
                preset,
                "**pytorch / fused**",
                "",
                *(f"{slow[p] / fast[p]:.2f}x" for p in phases),
                f"**{sum(slow.values()) / sum(fast.values()):.2f}x**",
                "",
            ]
        )
    report.table(
        ["preset", "path", "points", *phases, "step", "peak MB"],
        rows,
    )
    report.add(
        f"{args.train_repeats} interleaved steps per path after one warm-up each. Through "
        "the kernel the backward pass keeps no per-edge intermediate (it recomputes each "
        "block's messages): the softmax's peak and normaliser and the pooled order-0 "
        "inputs per node and head; the PyTorch path keeps about 9 kB per edge and layer at "
        "degree 4, 8 channels.",
        "",
    )


def bench_other_costs(report: Report, args) -> None:
    report.add("## Where else time goes (ms)", "")
    raw_xyz, raw_rgb, _ = scene(args.scene_points, spacing=None)
    rows = []

    def row(name: str, fn: Callable[[], object]) -> None:
        rows.append([name, measure(fn, args.repeats, args.budget).text()])

    row(
        f"crop to 2 m cube ({args.scene_points} pts)",
        lambda: crop_to_cube(raw_xyz, raw_rgb, (0, 0, 0), 2.0),
    )
    row(
        f"1 cm voxel grid ({args.scene_points} pts)",
        lambda: voxel_downsample(raw_xyz, raw_rgb, 0.01),
    )
    for n, k in args.fps:
        big = np.random.default_rng(0).uniform(-0.3, 0.3, size=(n, 3)).astype(np.float32)
        row(
            f"FPS {n} -> {k}, numpy loop (pointcloud.py)",
            lambda b=big, k=k: farthest_point_indices(b, k),
        )
        row(
            f"FPS {n} -> {k}, C++ (sampling.py)",
            lambda b=big, k=k: sampling.farthest_point_sample(b, b, k),
        )
        row(
            f"FPS {n} -> {k}, open3d (its fallback)",
            lambda b=big, k=k: sampling.farthest_point_indices_open3d(b, k),
        )
        # the same sample, stopped at the spacing the budget reaches instead of at k
        at_k = big[sampling.farthest_point_indices(big, k)]
        reached = float(cKDTree(at_k).query(big)[0].max()) * (1 + 1e-6)
        row(
            f"FPS {n} -> spacing {100 * reached:.1f} cm, spaced (sampling.py, C++)",
            lambda b=big, d=reached: sampling.spaced_indices(b, d),
        )
        row(
            f"FPS {n} -> spacing {100 * reached:.1f} cm, spaced (numpy, its fallback)",
            lambda b=big, d=reached: sampling.spaced_indices_numpy(b, d),
        )
    vox, vox_rgb = voxel_downsample(raw_xyz, raw_rgb, 0.01)
    pos = torch.as_tensor(vox, dtype=torch.float32)
    row(f"radius graph r=0.1, 32 nbrs ({len(vox)} pts; C++)", lambda: radius_graph(pos, 0.1, 32))
    row(
        f"radius graph r=0.1, 32 nbrs ({len(vox)} pts; cKDTree, its fallback)",
        lambda: radius_graph_kdtree(pos, 0.1, 32),
    )
    graph = radius_graph(pos, 0.1, 32)
    row(
        f"edge frames, L=4 ({graph.src.numel()} edges; PyTorch path)",
        lambda: EdgeFrames.from_vectors(graph.vec, 4),
    )
    radial = RadialEmbedding(0.1, 8)
    row(
        f"edge blocks ({graph.src.numel()} edges; fused kernel)",
        lambda: so2.build_edge_blocks(graph, radial),
    )
    points = as_point_batch([pos], [torch.as_tensor(vox_rgb, dtype=torch.float32)])
    centre = pos.mean(0, keepdim=True)
    row("ROI crop r1=0.2", lambda: region_of_interest(points, centre, 0.2, 16))
    demo = synthetic_demo(0, num_points=args.scene_points)
    with tempfile.TemporaryDirectory() as tmp:
        path = write_demo(Path(tmp) / "episode.npz", demo)
        row(f"read a demonstration ({args.scene_points} pts, .npz)", lambda: read_demo(path))
    cpu = RiEMannPolicy.from_yaml(PRESETS["cpu"]).config.preprocess
    dataset = DemoDataset([demo], cpu, ColorAugmentation())
    row(
        f"training sample, CPU preset (FPS to {cpu.max_points}, colour augmentation)",
        lambda: dataset[0],
    )
    report.table(["step", "median ms"], rows)
