"""Peak working memory of one call, measured in a fresh interpreter."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time

import torch

from riemann.bench.workloads import TrainingStep, network_step


def probe_memory(spec: dict) -> dict:
    """Run one measured call in a fresh interpreter; its peak RSS above the baseline (MB)."""
    code = "import sys; from riemann.bench.memory import memory_child; memory_child(sys.argv[1])"
    proc = subprocess.run(
        [sys.executable, "-c", code, json.dumps(spec)],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode:
        lines = proc.stderr.strip().splitlines()
        return {"error": lines[-1] if lines else f"exit code {proc.returncode}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def resident_mb() -> float:
    """Current resident set of this process (MB), from /proc."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def memory_child(spec_json: str) -> None:
    """Child side of :func:`probe_memory`: build, then sample the RSS while the step runs.

    The rise above the resident set just before the step is the step's peak working
    memory (``ru_maxrss`` would be dominated by imports and set-up).
    """
    spec = json.loads(spec_json)
    torch.set_num_threads(spec["threads"])
    if spec["kind"] == "network":
        step, _ = network_step(spec["backbone"], spec["degree"], spec["points"], spec["layers"])
    else:
        step = TrainingStep(spec["preset"], spec["points"], spec["fused"]).run
    before, peak, done = resident_mb(), [0.0], threading.Event()

    def sample() -> None:
        while not done.is_set():
            peak[0] = max(peak[0], resident_mb())
            done.wait(0.002)

    sampler = threading.Thread(target=sample)
    sampler.start()
    start = time.perf_counter()
    step()
    seconds = time.perf_counter() - start
    done.set()
    sampler.join()
    peak[0] = max(peak[0], resident_mb())
    print(json.dumps({"peak_mb": peak[0] - before, "seconds": seconds}))
