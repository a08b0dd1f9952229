"""Timing tools: medians of repeated runs, interleaved runs, the allocator setting."""

from __future__ import annotations

import ctypes
import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass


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


def timed(fn: Callable[[], object]) -> tuple[float, float]:
    """(wall, cpu) seconds of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - wall, time.process_time() - cpu


def measure(fn: Callable[[], object], repeats: int, budget: float) -> Timing:
    """Median wall time of ``fn`` after one warm-up; stops early once ``budget`` is spent.

    A warm-up slower than the budget counts as the only run.
    """
    first, first_cpu = timed(fn)
    if first > budget:
        return Timing(first, first_cpu, 1)
    walls, cpus, spent = [], [], first
    while len(walls) < repeats and (not walls or spent + statistics.median(walls) <= budget):
        wall, cpu = timed(fn)
        walls.append(wall)
        cpus.append(cpu)
        spent += wall
    return Timing(statistics.median(walls), statistics.median(cpus), len(walls))


def interleaved(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, Timing]:
    """Median times of several functions run in turn, so that load changes hit all alike."""
    for fn in fns.values():  # warm-up
        fn()
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            times[name].append(timed(fn))
    return {
        k: Timing(statistics.median(w for w, _ in v), statistics.median(c for _, c in v), len(v))
        for k, v in times.items()
    }


def ratio(slow: Timing, fast: Timing) -> str:
    """slow/fast of the wall times (and of the CPU times)."""
    if not (slow.runs and fast.runs) or slow.skipped or fast.skipped:
        return "-"
    return f"{slow.median / fast.median:.1f}x ({slow.cpu / fast.cpu:.1f}x)"
