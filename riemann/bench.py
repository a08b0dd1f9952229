"""``python -m riemann.bench``: where inference and training time goes, per backbone.

Tables (medians of repeated runs, both backbones measured in the same process so their
ratio is side by side):

1. one hidden->hidden layer, forward+backward (max degree 4, 8 channels);
2. one 4-layer network per backbone, max degree 2/3/4, 1k/4k/8192 points at ~1 cm
   spacing, 32 neighbours: forward, forward+backward and peak memory;
3. the whole policy's ``predict`` (pre-processing included) on a raw 8192-point scene
   at the paper and the CPU presets, and paper-preset training memory at batch size 4;
4. the other costs: crop, voxel grid, farthest-point sampling, radius graph, ROI crop,
   edge frames and edge blocks, data loading, the allocator setting, ``torch.compile`` of
   the so2 per-edge work, the fused so2 inference kernel against the PyTorch path (1 and
   ``--threads`` threads), and the size of the runs the so2 layers split their per-edge
   work into.

so2 inference (every forward without gradients: ``predict``, the forward column of the
network table) runs through the fused kernel (:mod:`riemann.nn.so2.kernel`); forward+backward
and training through the PyTorch path.

Peak memory is the peak resident set of a fresh subprocess (default allocator) above
its resident set just before the measured call. Configurations whose forward pass
exceeds ``--budget`` seconds are reported as skipped, and larger ones are not tried.
Writes ``results/bench/<machine>.md`` and prints it. ``--quick`` runs a small subset
(under a minute) as a smoke test.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np
import torch
from e3nn import o3

from riemann.data import sampling
from riemann.data.augment import ColorAugmentation
from riemann.data.batch import as_point_batch
from riemann.data.datamodule import DemoDataset
from riemann.data.demo import read_demo, write_demo
from riemann.data.pointcloud import crop_to_cube, farthest_point_indices, voxel_downsample
from riemann.data.synthetic import synthetic_demo
from riemann.model import RiEMannPolicy, policy_loss
from riemann.nn import BackboneConfig, build_backbone, hidden_irreps, radius_graph, so2
from riemann.nn.layers import RadialEmbedding
from riemann.nn.so2 import Execution, SO2AttentionLayer, set_execution
from riemann.nn.so2 import kernel as fused
from riemann.nn.tp import AttentionLayer
from riemann.nn.wigner import EdgeFrames

BACKBONES = ("tp", "so2")
INPUT_IRREPS, OUTPUT_IRREPS = "4x0e", "1x0e + 1x1e"
PRESETS = {"paper": "model/paper.yaml", "cpu": "model/cpu.yaml"}


def keep_freed_memory() -> None:
    """Serve large tensors from the heap and never hand freed memory back (glibc only).

    By default glibc maps every allocation above 32 MB afresh and unmaps it on free, so
    each large temporary pays page faults; measured here, that alone doubles the cost of
    memory-bound steps. Process-wide, for inference and benchmarking.
    """
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:  # pragma: no cover - not glibc
        return
    libc.mallopt(-4, 0)  # M_MMAP_MAX: never mmap
    libc.mallopt(-1, 2**31 - 1)  # M_TRIM_THRESHOLD (a C int): never trim the heap


# ---------------------------------------------------------------------------- scenes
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


# ---------------------------------------------------------------------------- timing
@dataclass
class Timing:
    """Median wall and CPU (process) seconds over ``runs`` runs.

    On a shared machine the CPU time is the steadier number: it counts only the time the
    process was actually running. ``skipped``: the budget ruled the measurement out.
    """

    median: float = math.nan
    cpu: float = math.nan
    runs: int = 0
    skipped: bool = False

    def text(self) -> str:
        if self.skipped:
            return "skipped"
        if not self.runs:
            return "-"
        suffix = "" if self.runs > 1 else ", 1 run"
        return f"{self.median * 1e3:.0f} ({self.cpu * 1e3:.0f}{suffix})"


def _timed(fn: Callable[[], object]) -> tuple[float, float]:
    """(wall, cpu) seconds of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - wall, time.process_time() - cpu


def measure(fn: Callable[[], object], repeats: int, budget: float) -> Timing:
    """Median wall time of ``fn`` after one warm-up; stops early once ``budget`` is spent.

    A warm-up slower than the budget counts as the only run.
    """
    first, first_cpu = _timed(fn)
    if first > budget:
        return Timing(first, first_cpu, 1)
    walls, cpus, spent = [], [], first
    while len(walls) < repeats and (not walls or spent + statistics.median(walls) <= budget):
        wall, cpu = _timed(fn)
        walls.append(wall)
        cpus.append(cpu)
        spent += wall
    return Timing(statistics.median(walls), statistics.median(cpus), len(walls))


def _interleaved(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, Timing]:
    """Median times of several functions run in turn, so that load changes hit all alike."""
    for fn in fns.values():  # warm-up
        fn()
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            times[name].append(_timed(fn))
    return {
        k: Timing(statistics.median(w for w, _ in v), statistics.median(c for _, c in v), len(v))
        for k, v in times.items()
    }


# ---------------------------------------------------------------------------- memory
def _probe_memory(spec: dict) -> dict:
    """Run one measured call in a fresh interpreter; its peak RSS above the baseline (MB)."""
    code = "import json, sys; from riemann.bench import _memory_child; _memory_child(sys.argv[1])"
    proc = subprocess.run(
        [sys.executable, "-c", code, json.dumps(spec)],
        capture_output=True, text=True, check=False,
    )
    if proc.returncode:
        lines = proc.stderr.strip().splitlines()
        return {"error": lines[-1] if lines else f"exit code {proc.returncode}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _resident_mb() -> float:
    """Current resident set of this process (MB), from /proc."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _memory_child(spec_json: str) -> None:
    """Child side of :func:`_probe_memory`: build, then sample the RSS while the step runs.

    The rise above the resident set just before the step is the step's peak working
    memory (``ru_maxrss`` would be dominated by imports and set-up).
    """
    spec = json.loads(spec_json)
    torch.set_num_threads(spec["threads"])
    if spec["kind"] == "network":
        step, _ = _network_step(spec["backbone"], spec["degree"], spec["points"], spec["layers"])
    else:
        step = _training_step(spec["backbone"], spec["batch"], spec["points"])
    before, peak, done = _resident_mb(), [0.0], threading.Event()

    def sample() -> None:
        while not done.is_set():
            peak[0] = max(peak[0], _resident_mb())
            done.wait(0.002)

    sampler = threading.Thread(target=sample)
    sampler.start()
    start = time.perf_counter()
    step()
    seconds = time.perf_counter() - start
    done.set()
    sampler.join()
    peak[0] = max(peak[0], _resident_mb())
    print(json.dumps({"peak_mb": peak[0] - before, "seconds": seconds}))


# ---------------------------------------------------------------------------- workloads
def _network_step(backbone: str, degree: int, points: int, layers: int, forward_only=False):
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


def _layer_step(backbone: str, points: int, degree: int, channels: int = 8):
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


def _training_step(backbone: str, batch: int, points: int):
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
        out = policy(xyz, rgb, roi_center=centre, orientation_center=centre, pool_center=centre)
        policy_loss(out, target)["total"].backward()

    return step


# ---------------------------------------------------------------------------- report
@dataclass
class Report:
    """Markdown sections, printed as they are completed."""

    lines: list[str] = field(default_factory=list)

    def add(self, *lines: str) -> None:
        for line in lines:
            print(line, flush=True)
        self.lines.extend(lines)

    def table(self, header: list[str], rows: list[list[str]]) -> None:
        self.header(header)
        for row in rows:
            self.row(row)
        self.add("")

    def header(self, header: list[str]) -> None:
        self.add("| " + " | ".join(header) + " |", "|" + "---|" * len(header))

    def row(self, row: list[str]) -> None:
        self.add("| " + " | ".join(row) + " |")


def _ratio(slow: Timing, fast: Timing) -> str:
    """slow/fast of the wall times (and of the CPU times)."""
    if not (slow.runs and fast.runs) or slow.skipped or fast.skipped:
        return "-"
    return f"{slow.median / fast.median:.1f}x ({slow.cpu / fast.cpu:.1f}x)"


def machine_name() -> str:
    """A file-name slug for the hardware: CPU model and core count."""
    name = platform.processor() or "cpu"
    try:
        with open("/proc/cpuinfo") as f:
            name = next(x.split(":", 1)[1] for x in f if x.startswith("model name"))
    except (OSError, StopIteration):
        pass
    name = f"{name}-{os.cpu_count()}cpu"
    slug = "".join(c if c.isalnum() else "-" for c in name.strip().lower())
    return "-".join(p for p in slug.split("-") if p and p not in ("r", "tm", "processor"))


# ---------------------------------------------------------------------------- sections
def bench_layer(report: Report, args) -> None:
    report.add(f"## One layer, max degree {args.layer_degree}, 8 channels, forward+backward "
               f"({args.layer_points} points, 32 neighbours; ms, runs interleaved)", "")
    steps, edges = {}, 0
    for b in BACKBONES:
        steps[b], _, edges = _layer_step(b, args.layer_points, args.layer_degree)
    t = _interleaved(steps, args.layer_repeats)
    report.table(
        ["edges", "tp", "so2", "tp/so2"],
        [[str(edges), t["tp"].text(), t["so2"].text(), _ratio(t["tp"], t["so2"])]],
    )


def bench_networks(report: Report, args) -> None:
    report.add(f"## One network ({args.layers} layers, 8 channels, radius 0.07 m, 32 "
               "neighbours): median ms, peak MB", "")
    report.header(["L", "points", "edges", "tp fwd", "tp fwd+bwd", "tp MB", "so2 fwd",
                   "so2 fwd+bwd", "so2 MB", "fwd tp/so2", "fwd+bwd tp/so2"])
    for degree in args.degrees:
        too_slow = {b: b not in args.backbones for b in BACKBONES}
        for points in args.points:
            cells, results = [], {}
            for b in BACKBONES:
                fwd = fb = Timing(skipped=True)
                mem = "-"
                edges = "-"
                if not too_slow[b]:
                    step, edges = _network_step(b, degree, points, args.layers, forward_only=True)
                    fwd = measure(step, args.repeats, args.budget)
                    too_slow[b] = fwd.median > args.budget / 3
                    if not too_slow[b]:
                        step, _ = _network_step(b, degree, points, args.layers)
                        fb = measure(step, args.repeats, args.budget)
                        if args.memory:
                            probe = _probe_memory({
                                "kind": "network", "backbone": b, "degree": degree,
                                "points": points, "layers": args.layers, "threads": args.threads,
                            })
                            mem = f"{probe['peak_mb']:.0f}" if "peak_mb" in probe else "error"
                results[b] = (fwd, fb)
                cells += [fwd.text(), fb.text(), mem]
            report.row([str(degree), str(points), str(edges), *cells,
                        _ratio(results["tp"][0], results["so2"][0]),
                        _ratio(results["tp"][1], results["so2"][1])])
    report.add("")


def _policy_graph_sizes(policy: RiEMannPolicy, xyz: np.ndarray, rgb: np.ndarray) -> str:
    """Nodes/edges seen by phi and by the psi networks on one pre-processed scene."""
    x, c = policy.preprocess(xyz, rgb)
    pts = torch.as_tensor(x, dtype=torch.float32)
    with torch.no_grad():
        out = policy([pts], [torch.as_tensor(c, dtype=torch.float32)])
    cfg = policy.config
    phi = radius_graph(pts, cfg.saliency.radius, cfg.saliency.max_neighbors)
    psi = radius_graph(out.roi.xyz, cfg.orientation.radius, cfg.orientation.max_neighbors)
    return f"{len(x)} / {phi.src.numel()} (phi), {out.roi.xyz.shape[0]} / {psi.src.numel()} (psi)"


def bench_policy(report: Report, args) -> None:
    report.add(f"## Whole policy on a raw {args.scene_points}-point scene (ms): `predict` "
               "(pre-processing included), and the networks alone on the pre-processed cloud",
               "")
    xyz, rgb, _ = scene(args.scene_points, spacing=None)
    rows = []
    for preset in args.presets:
        path = PRESETS[preset]
        for b in BACKBONES:
            torch.manual_seed(0)
            policy = RiEMannPolicy.from_yaml(path, {"backbone": b}).eval()
            sizes = _policy_graph_sizes(policy, xyz, rgb)
            # The tp paper preset takes minutes per call here: one run.
            budget = args.budget if not (b == "tp" and preset == "paper") else 0.0
            predict = measure(lambda p=policy: p.predict(xyz, rgb), args.repeats, budget)
            cloud = [torch.as_tensor(a, dtype=torch.float32) for a in policy.preprocess(xyz, rgb)]
            with torch.no_grad():
                nets = measure(lambda p=policy, c=cloud: p([c[0]], [c[1]]), args.repeats, budget)
            rows.append([preset, b, sizes, predict.text(), nets.text()])
    report.table(["preset", "backbone", "nodes / edges", "predict", "networks only"], rows)


def bench_training(report: Report, args) -> None:
    """Peak memory of one paper-preset training step (so2, per-edge recomputation on)."""
    probe = _probe_memory({"kind": "training", "backbone": "so2", "batch": args.train_batch,
                           "points": args.scene_points, "threads": args.threads})
    result = (f"peak RSS rise {probe['peak_mb']:.0f} MB, {probe['seconds']:.1f} s for "
              "forward+backward" if "peak_mb" in probe else f"failed: {probe['error']}")
    report.add("## Training memory", "",
               f"Paper preset, so2 with `recompute=True`, batch {args.train_batch} of raw "
               f"{args.scene_points}-point scenes (ROI and pooling at the target): {result}. "
               "Without recomputation the per-edge intermediates of all 12 layers are kept "
               "(about 9 kB per edge and layer at degree 4, see the network table), which "
               "does not fit this machine at batch 4. The tp backbone is not run: its "
               "forward alone takes minutes per scene here.", "")


def bench_other_costs(report: Report, args) -> None:
    report.add("## Where else time goes (ms)", "")
    raw_xyz, raw_rgb, _ = scene(args.scene_points, spacing=None)
    rows = []

    def row(name: str, fn: Callable[[], object]) -> None:
        rows.append([name, measure(fn, args.repeats, args.budget).text()])

    row(f"crop to 2 m cube ({args.scene_points} pts)",
        lambda: crop_to_cube(raw_xyz, raw_rgb, (0, 0, 0), 2.0))
    row(f"1 cm voxel grid ({args.scene_points} pts)",
        lambda: voxel_downsample(raw_xyz, raw_rgb, 0.01))
    for n, k in args.fps:
        big = np.random.default_rng(0).uniform(-0.3, 0.3, size=(n, 3)).astype(np.float32)
        row(f"FPS {n} -> {k}, numpy loop (pointcloud.py)",
            lambda b=big, k=k: farthest_point_indices(b, k))
        row(f"FPS {n} -> {k}, open3d (sampling.py)",
            lambda b=big, k=k: sampling.farthest_point_sample(b, b, k))
    vox, vox_rgb = voxel_downsample(raw_xyz, raw_rgb, 0.01)
    pos = torch.as_tensor(vox, dtype=torch.float32)
    row(f"radius graph r=0.1, 32 nbrs ({len(vox)} pts)", lambda: radius_graph(pos, 0.1, 32))
    graph = radius_graph(pos, 0.1, 32)
    row(f"edge frames, L=4 ({graph.src.numel()} edges; PyTorch path)",
        lambda: EdgeFrames.from_vectors(graph.vec, 4))
    radial = RadialEmbedding(0.1, 8)
    row(f"edge blocks ({graph.src.numel()} edges; fused kernel)",
        lambda: so2.build_edge_blocks(graph, radial))
    points = as_point_batch([pos], [torch.as_tensor(vox_rgb, dtype=torch.float32)])
    centre = pos.mean(0, keepdim=True)
    row("ROI crop r1=0.2", lambda: points.region(centre, 0.2, 16))
    demo = synthetic_demo(0, num_points=args.scene_points)
    with tempfile.TemporaryDirectory() as tmp:
        path = write_demo(Path(tmp) / "episode.npz", demo)
        row(f"read a demonstration ({args.scene_points} pts, .npz)", lambda: read_demo(path))
    cpu = RiEMannPolicy.from_yaml(PRESETS["cpu"]).config.preprocess
    dataset = DemoDataset([demo], cpu, ColorAugmentation())
    row(f"training sample, CPU preset (FPS to {cpu.max_points}, colour augmentation)",
        lambda: dataset[0])
    report.table(["step", "median ms"], rows)


def bench_compile(report: Report, args) -> None:
    """so2 ``predict`` with the per-edge work eager and through ``torch.compile``."""
    report.add("## torch.compile of the so2 per-edge work (`set_execution(p, compiled=True)`): "
               f"`predict` on a raw {args.scene_points}-point scene (ms, runs interleaved)", "")
    xyz, rgb, _ = scene(args.scene_points, spacing=None)
    rows = []
    for preset in args.presets:
        torch.manual_seed(0)
        policy = RiEMannPolicy.from_yaml(PRESETS[preset], {"backbone": "so2"}).eval()
        set_execution(policy, fused=False)  # compile acts on the PyTorch path
        eager = policy.predict(xyz, rgb)["pose"]
        start = time.perf_counter()
        try:
            set_execution(policy, compiled=True)
            compiled = policy.predict(xyz, rgb)["pose"]
        except Exception as e:  # noqa: BLE001 - report why, keep the other tables
            report.add(f"torch.compile failed: {type(e).__name__}: {str(e).splitlines()[0]}", "")
            return
        first = time.perf_counter() - start
        gap = float(np.abs(eager - compiled).max())

        def run(enabled: bool, p=policy) -> None:
            set_execution(p, compiled=enabled)
            p.predict(xyz, rgb)

        t = _interleaved({"eager": lambda r=run: r(False), "compiled": lambda r=run: r(True)},
                         args.repeats)
        rows.append([preset, t["eager"].text(), t["compiled"].text(),
                     _ratio(t["eager"], t["compiled"]), f"{first:.0f}", f"{gap:.1e}"])
    report.table(["preset", "eager", "compiled", "eager/compiled", "first compiled call (s)",
                  "largest pose difference"], rows)


def bench_fused(report: Report, args) -> None:
    """so2 ``predict`` through the fused C++ kernel against the PyTorch path, by threads."""
    report.add(f"## Fused so2 inference kernel (`riemann.nn.so2.kernel`) against the PyTorch path: "
               f"`predict` on a raw {args.scene_points}-point scene (ms, runs interleaved)", "")
    if fused.kernel() is None:
        report.add("The kernel could not be built here (see the warning).", "")
        return
    xyz, rgb, _ = scene(args.scene_points, spacing=None)
    rows = []
    for preset in args.presets:
        torch.manual_seed(0)
        policy = RiEMannPolicy.from_yaml(PRESETS[preset], {"backbone": "so2"}).eval()

        def run(enabled: bool, p=policy) -> np.ndarray:
            set_execution(p, fused=enabled)
            return p.predict(xyz, rgb)["pose"]

        gap = float(np.abs(run(False) - run(True)).max())
        for threads in sorted({1, args.threads}):
            torch.set_num_threads(threads)
            t = _interleaved({"pytorch": lambda r=run: r(False), "fused": lambda r=run: r(True)},
                             args.repeats)
            rows.append([preset, str(threads), t["pytorch"].text(), t["fused"].text(),
                         _ratio(t["pytorch"], t["fused"]), f"{gap:.1e}"])
        torch.set_num_threads(args.threads)
    report.table(["preset", "threads", "PyTorch path", "fused", "PyTorch/fused",
                  "largest pose difference"], rows)


def bench_chunks(report: Report, args) -> None:
    """The so2 saliency network's forward by edges per run (``Execution.edges_per_run``) on
    the PyTorch path."""
    preset = "paper" if "paper" in args.presets else args.presets[0]
    policy = RiEMannPolicy.from_yaml(PRESETS[preset], {"backbone": "so2"}).eval()
    set_execution(policy, fused=False)
    xyz, rgb, _ = scene(args.scene_points, spacing=None)
    cloud = [torch.as_tensor(a, dtype=torch.float32) for a in policy.preprocess(xyz, rgb)]
    points = as_point_batch([cloud[0]], [cloud[1]])
    edges = policy.saliency.build_graph(points.xyz, points.batch).src.numel()
    report.add(f"## so2 saliency network ({preset} preset, {edges} edges), forward on the "
               "PyTorch path, by edges per run of the per-edge work (ms, runs interleaved)", "")
    default = Execution().edges_per_run

    def forward(size: int) -> None:
        set_execution(policy, edges_per_run=size)
        with torch.no_grad():
            policy.saliency(points.xyz, points.features(torch.float32), points.batch)

    sizes = {f"{n}{' (default)' if n == default else ''}": n for n in (512, 1024, 2048, 4096)}
    sizes["one run"] = edges
    t = _interleaved({k: lambda n=n: forward(n) for k, n in sizes.items()}, args.repeats)
    report.table(list(sizes), [[t[k].text() for k in sizes]])


def bench_allocator(report: Report, args) -> None:
    """The so2 paper-preset inference with and without :func:`keep_freed_memory`."""
    code = (
        "import sys, time, statistics, torch; from riemann import bench\n"
        "if sys.argv[1] == '1': bench.keep_freed_memory()\n"
        "torch.set_num_threads(int(sys.argv[2]))\n"
        "x, c, _ = bench.scene(int(sys.argv[3]), spacing=None)\n"
        "p = bench.RiEMannPolicy.from_yaml('model/paper.yaml', {'backbone': 'so2'}).eval()\n"
        "p.predict(x, c); t = []\n"
        "for _ in range(int(sys.argv[4])):\n"
        "    s = time.perf_counter(); p.predict(x, c); t.append(time.perf_counter() - s)\n"
        "print(statistics.median(t))\n"
    )
    cells = []
    for flag in ("0", "1"):
        proc = subprocess.run(
            [sys.executable, "-c", code, flag, str(args.threads), str(args.scene_points),
             str(args.repeats)], capture_output=True, text=True, check=False,
        )
        out = proc.stdout.strip().splitlines()
        cells.append(f"{float(out[-1]) * 1e3:.0f}" if proc.returncode == 0 and out else "error")
    report.add("## Allocator: so2 paper-preset `predict`, default glibc vs "
               "`keep_freed_memory()` (ms, separate processes)", "")
    report.table(["default", "keep_freed_memory"], [cells])


SECTIONS = {
    "layer": bench_layer,
    "policy": bench_policy,
    "training": bench_training,
    "other": bench_other_costs,
    "networks": bench_networks,
    "allocator": bench_allocator,
    "compile": bench_compile,
    "fused": bench_fused,
    "chunks": bench_chunks,
}


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m riemann.bench", description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="small subset, under a minute")
    p.add_argument("--out", type=Path, default=Path("results/bench"))
    p.add_argument("--machine", default=None, help="file name (default: from the hardware)")
    p.add_argument("--threads", type=int, default=min(2, os.cpu_count() or 1))
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--budget", type=float, default=60.0, help="seconds per measurement")
    p.add_argument("--backbones", default=",".join(BACKBONES),
                   help="comma-separated backbones for the network table")
    p.add_argument("--presets", default=None,
                   help="comma-separated model presets for the policy section "
                   f"({','.join(PRESETS)}; default: all, --quick: cpu)")
    p.add_argument("--sections", default=None,
                   help=f"comma-separated subset of {','.join(SECTIONS)} (default: all; "
                   "--quick leaves out allocator and compile)")
    args = p.parse_args(argv)
    full = not args.quick
    args.degrees = [2, 3, 4] if full else [2]
    args.points = [1024, 4096, 8192] if full else [96]
    args.layers = 4 if full else 1
    args.layer_degree = 4 if full else 2
    args.layer_points = 1024 if full else 64
    args.layer_repeats = 3 if full else 2
    args.presets = args.presets.split(",") if args.presets else (
        list(PRESETS) if full else ["cpu"])
    if set(args.presets) - set(PRESETS):
        p.error(f"unknown presets {sorted(set(args.presets) - set(PRESETS))}; "
                f"expected some of {list(PRESETS)}")
    args.scene_points = 8192 if full else 512
    args.fps = [(8192, 1024), (49152, 8192)] if full else [(2048, 256)]
    args.train_batch = 4
    args.memory = full
    if args.quick:
        args.repeats, args.budget = min(args.repeats, 2), min(args.budget, 10.0)
    default = list(SECTIONS) if full else ["layer", "policy", "other", "networks", "fused",
                                            "chunks"]
    if not args.memory and "training" in (args.sections or ""):
        p.error("the training section measures memory: not with --quick")
    args.sections = args.sections.split(",") if args.sections else default
    args.backbones = args.backbones.split(",")
    unknown = sorted(set(args.sections) - set(SECTIONS))
    if unknown:
        p.error(f"unknown sections {unknown}; expected some of {list(SECTIONS)}")
    return args


def main(argv: list[str] | None = None) -> Path:
    args = parse_args(argv)
    keep_freed_memory()
    torch.set_num_threads(args.threads)
    report = Report()
    load = os.getloadavg()
    report.add(
        f"# Benchmark: {machine_name()}{' (quick)' if args.quick else ''}", "",
        f"torch {torch.__version__}, {args.threads} threads, Python {platform.python_version()}"
        f"; load average at start {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (shared "
        "machine: other jobs ran meanwhile, so absolute times are pessimistic; ratios come "
        "from interleaved or back-to-back runs). Times are `wall (CPU)` ms: CPU is the "
        "process time of all threads, the steadier figure when the machine is shared. "
        f"Command: `python -m riemann.bench {' '.join(sys.argv[1:] if argv is None else argv)}`.",
        "",
    )
    start = time.perf_counter()
    name = args.machine or machine_name() + ("-quick" if args.quick else "")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{name}.md"
    for section in args.sections:
        SECTIONS[section](report, args)
        path.write_text("\n".join(report.lines) + "\n")  # keep what is done so far
    load = os.getloadavg()
    report.add(f"Total {time.perf_counter() - start:.0f} s; load average at end "
               f"{load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}.")
    path.write_text("\n".join(report.lines) + "\n")
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    main()
