"""The benchmark's sections: one function per table, ``SECTIONS`` by name."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import torch

from riemann.bench.memory import probe_memory
from riemann.bench.pipeline import bench_other_costs, bench_training
from riemann.bench.report import Report
from riemann.bench.timing import Timing, interleaved, measure, ratio
from riemann.bench.workloads import (
    BACKBONES,
    PRESETS,
    layer_step,
    network_step,
    scene,
)
from riemann.data.batch import as_point_batch
from riemann.nn import radius_graph
from riemann.nn.so2 import Execution, set_execution
from riemann.nn.so2 import kernel as fused
from riemann.policy import RiEMannPolicy
from riemann.policy.model import input_features


def bench_layer(report: Report, args) -> None:
    report.add(
        f"## One layer, max degree {args.layer_degree}, 8 channels, forward+backward "
        f"({args.layer_points} points, 32 neighbours; ms, runs interleaved)",
        "",
    )
    steps, edges = {}, 0
    for b in BACKBONES:
        steps[b], _, edges = layer_step(b, args.layer_points, args.layer_degree)
    t = interleaved(steps, args.layer_repeats)
    report.table(
        ["edges", "tp", "so2", "tp/so2"],
        [[str(edges), t["tp"].text(), t["so2"].text(), ratio(t["tp"], t["so2"])]],
    )


def bench_networks(report: Report, args) -> None:
    report.add(
        f"## One network ({args.layers} layers, 8 channels, radius 0.07 m, 32 "
        "neighbours): median ms, peak MB",
        "",
    )
    report.header(
        [
            "L",
            "points",
            "edges",
            "tp fwd",
            "tp fwd+bwd",
            "tp MB",
            "so2 fwd",
            "so2 fwd+bwd",
            "so2 MB",
            "fwd tp/so2",
            "fwd+bwd tp/so2",
        ]
    )
    for degree in args.degrees:
        too_slow = {b: b not in args.backbones for b in BACKBONES}
        for points in args.points:
            cells, results = [], {}
            for b in BACKBONES:
                fwd = fb = Timing(skipped=True)
                mem = "-"
                edges = "-"
                if not too_slow[b]:
                    step, edges = network_step(b, degree, points, args.layers, forward_only=True)
                    fwd = measure(step, args.repeats, args.budget)
                    too_slow[b] = fwd.median > args.budget / 3
                    if not too_slow[b]:
                        step, _ = network_step(b, degree, points, args.layers)
                        fb = measure(step, args.repeats, args.budget)
                        if args.memory:
                            probe = probe_memory(
                                {
                                    "kind": "network",
                                    "backbone": b,
                                    "degree": degree,
                                    "points": points,
                                    "layers": args.layers,
                                    "threads": args.threads,
                                }
                            )
                            mem = f"{probe['peak_mb']:.0f}" if "peak_mb" in probe else "error"
                results[b] = (fwd, fb)
                cells += [fwd.text(), fb.text(), mem]
            report.row(
                [
                    str(degree),
                    str(points),
                    str(edges),
                    *cells,
                    ratio(results["tp"][0], results["so2"][0]),
                    ratio(results["tp"][1], results["so2"][1]),
                ]
            )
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
    report.add(
        f"## Whole policy on a raw {args.scene_points}-point scene (ms): `predict` "
        "(pre-processing included), and the networks alone on the pre-processed cloud",
        "",
    )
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


def bench_compile(report: Report, args) -> None:
    """so2 ``predict`` with the per-edge work eager and through ``torch.compile``."""
    report.add(
        "## torch.compile of the so2 per-edge work (`set_execution(p, compiled=True)`): "
        f"`predict` on a raw {args.scene_points}-point scene (ms, runs interleaved)",
        "",
    )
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

        t = interleaved(
            {"eager": lambda r=run: r(False), "compiled": lambda r=run: r(True)}, args.repeats
        )
        rows.append(
            [
                preset,
                t["eager"].text(),
                t["compiled"].text(),
                ratio(t["eager"], t["compiled"]),
                f"{first:.0f}",
                f"{gap:.1e}",
            ]
        )
    report.table(
        [
            "preset",
            "eager",
            "compiled",
            "eager/compiled",
            "first compiled call (s)",
            "largest pose difference",
        ],
        rows,
    )


def bench_fused(report: Report, args) -> None:
    """so2 ``predict`` through the fused C++ kernel against the PyTorch path, by threads."""
    report.add(
        f"## Fused so2 inference kernel (`riemann.nn.so2.kernel`) against the PyTorch path: "
        f"`predict` on a raw {args.scene_points}-point scene (ms, runs interleaved)",
        "",
    )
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
            t = interleaved(
                {"pytorch": lambda r=run: r(False), "fused": lambda r=run: r(True)}, args.repeats
            )
            rows.append(
                [
                    preset,
                    str(threads),
                    t["pytorch"].text(),
                    t["fused"].text(),
                    ratio(t["pytorch"], t["fused"]),
                    f"{gap:.1e}",
                ]
            )
        torch.set_num_threads(args.threads)
    report.table(
        ["preset", "threads", "PyTorch path", "fused", "PyTorch/fused", "largest pose difference"],
        rows,
    )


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
    report.add(
        f"## so2 saliency network ({preset} preset, {edges} edges), forward on the "
        "PyTorch path, by edges per run of the per-edge work (ms, runs interleaved)",
        "",
    )
    default = Execution().edges_per_run

    def forward(size: int) -> None:
        set_execution(policy, edges_per_run=size)
        with torch.no_grad():
            policy.saliency(points.xyz, input_features(points, torch.float32), points.batch)

    sizes = {f"{n}{' (default)' if n == default else ''}": n for n in (512, 1024, 2048, 4096)}
    sizes["one run"] = edges
    t = interleaved({k: lambda n=n: forward(n) for k, n in sizes.items()}, args.repeats)
    report.table(list(sizes), [[t[k].text() for k in sizes]])


def bench_allocator(report: Report, args) -> None:
    """The so2 paper-preset inference with and without :func:`keep_freed_memory`."""
    code = (
        "import sys, time, statistics, torch\n"
        "from riemann.bench.timing import keep_freed_memory\n"
        "from riemann.bench.workloads import scene\n"
        "from riemann.policy import RiEMannPolicy\n"
        "if sys.argv[1] == '1': keep_freed_memory()\n"
        "torch.set_num_threads(int(sys.argv[2]))\n"
        "x, c, _ = scene(int(sys.argv[3]), spacing=None)\n"
        "p = RiEMannPolicy.from_yaml('model/paper.yaml', {'backbone': 'so2'}).eval()\n"
        "p.predict(x, c); t = []\n"
        "for _ in range(int(sys.argv[4])):\n"
        "    s = time.perf_counter(); p.predict(x, c); t.append(time.perf_counter() - s)\n"
        "print(statistics.median(t))\n"
    )
    cells = []
    for flag in ("0", "1"):
        proc = subprocess.run(
            [
                sys.executable,
                "-c",
                code,
                flag,
                str(args.threads),
                str(args.scene_points),
                str(args.repeats),
            ],
            capture_output=True,
            text=True,
            check=False,
        )
        out = proc.stdout.strip().splitlines()
        cells.append(f"{float(out[-1]) * 1e3:.0f}" if proc.returncode == 0 and out else "error")
    report.add(
        "## Allocator: so2 paper-preset `predict`, default glibc vs "
        "`keep_freed_memory()` (ms, separate processes)",
        "",
    )
    report.table(["default", "keep_freed_memory"], [cells])


def bench_turns(report: Report, args) -> None:
    """``predict`` of the shipped stage policies by the turns of the scene it averages
    (:mod:`riemann.policy.turns`), runs interleaved; the tables use 8."""
    from riemann.experiments.presets import shipped_checkpoint
    from riemann.sim import STAGES

    report.add(
        f"## Test-time turns: `predict(xyz, rgb, turns)` of the shipped policies on a raw "
        f"{args.scene_points}-point scene (ms, runs interleaved; ratio to one turn)",
        "",
    )
    xyz, rgb, _ = scene(args.scene_points, spacing=None)
    counts = args.turns
    rows = []
    for task in args.turn_tasks:
        for stage in STAGES[task]:
            policy = RiEMannPolicy.load(shipped_checkpoint(task, stage))
            t = interleaved(
                {k: lambda k=k, p=policy: p.predict(xyz, rgb, k) for k in counts}, args.repeats
            )
            rows.append(
                [f"{task} {stage}", *(t[k].text() for k in counts)]
                + [ratio(t[k], t[counts[0]]) for k in counts[1:]]
            )
    report.table(
        [
            "stage",
            *(f"{k} turn{'s' * (k > 1)}" for k in counts),
            *(f"{k}/{counts[0]}" for k in counts[1:]),
        ],
        rows,
    )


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
    "turns": bench_turns,
}
