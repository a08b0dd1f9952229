"""Smoke test of ``python -m riemann.bench --quick`` and of its timing helpers."""

from __future__ import annotations

import math

from riemann import bench


def test_measure_stops_at_the_budget():
    calls = []
    timing = bench.measure(lambda: calls.append(1), repeats=3, budget=10.0)
    assert timing.runs == 3 and len(calls) == 4  # one warm-up
    assert timing.median >= 0 and timing.cpu >= 0
    slow = bench.measure(lambda: calls.append(1), repeats=3, budget=-1.0)
    assert slow.runs == 1 and "1 run" in slow.text()
    assert bench.Timing(skipped=True).text() == "skipped"
    assert math.isnan(bench.Timing().median)


def test_quick_bench_writes_its_tables(tmp_path):
    path = bench.main(["--quick", "--threads", "1", "--out", str(tmp_path), "--machine", "m"])
    text = path.read_text()
    assert path == tmp_path / "m.md"
    for heading in (
        "## One layer",
        "## One network",
        "## Whole policy",
        "## Where else",
        "## Fused so2 inference kernel",
        "## so2 saliency network",
    ):
        assert heading in text
    assert "FPS 2048 -> 256, open3d" in text
    table = [line for line in text.splitlines() if line.startswith("| 2 | 96 |")]
    assert len(table) == 1 and "skipped" not in table[0]
