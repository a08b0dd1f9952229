"""The command line of ``python -m riemann.bench``."""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import torch

from riemann.bench.report import Report, machine_name
from riemann.bench.sections import SECTIONS
from riemann.bench.timing import keep_freed_memory
from riemann.bench.workloads import (
    BACKBONES,
    PRESETS,
)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="python -m riemann.bench",
        description="Where inference and training time goes, per backbone.",
    )
    p.add_argument("--quick", action="store_true", help="small subset, under a minute")
    p.add_argument("--out", type=Path, default=Path("results/bench"))
    p.add_argument("--machine", default=None, help="file name (default: from the hardware)")
    p.add_argument("--threads", type=int, default=min(2, os.cpu_count() or 1))
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--budget", type=float, default=60.0, help="seconds per measurement")
    p.add_argument(
        "--backbones",
        default=",".join(BACKBONES),
        help="comma-separated backbones for the network table",
    )
    p.add_argument(
        "--presets",
        default=None,
        help="comma-separated model presets for the policy section "
        f"({','.join(PRESETS)}; default: all, --quick: cpu)",
    )
    p.add_argument(
        "--sections",
        default=None,
        help=f"comma-separated subset of {','.join(SECTIONS)} (default: all; "
        "--quick leaves out allocator and compile)",
    )
    args = p.parse_args(argv)
    full = not args.quick
    args.degrees = [2, 3, 4] if full else [2]
    args.points = [1024, 4096, 8192] if full else [96]
    args.layers = 4 if full else 1
    args.layer_degree = 4 if full else 2
    args.layer_points = 1024 if full else 64
    args.layer_repeats = 3 if full else 2
    args.presets = args.presets.split(",") if args.presets else (list(PRESETS) if full else ["cpu"])
    if set(args.presets) - set(PRESETS):
        p.error(
            f"unknown presets {sorted(set(args.presets) - set(PRESETS))}; "
            f"expected some of {list(PRESETS)}"
        )
    args.scene_points = 8192 if full else 512
    args.fps = [(8192, 1024), (49152, 8192)] if full else [(2048, 256)]
    args.train_presets = ["cpu", "sim", "paper"] if full else ["cpu"]
    args.train_repeats = 5 if full else 1
    args.memory = full
    args.turns = [1, 2, 4, 8] if full else [1, 2]
    args.turn_tasks = ["mug_on_rack", "plane_on_shelf", "turn_faucet"] if full else ["mug_on_rack"]
    if args.quick:
        args.repeats, args.budget = min(args.repeats, 2), min(args.budget, 10.0)
    default = (
        list(SECTIONS) if full else ["layer", "policy", "other", "networks", "fused", "chunks"]
    )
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
        f"# Benchmark: {machine_name()}{' (quick)' if args.quick else ''}",
        "",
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
    report.add(
        f"Total {time.perf_counter() - start:.0f} s; load average at end "
        f"{load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}."
    )
    path.write_text("\n".join(report.lines) + "\n")
    print(f"wrote {path}")
    return path
