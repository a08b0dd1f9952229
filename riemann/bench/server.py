"""``python -m riemann.bench.server``: the predict server under load on loopback.

Starts ``python -m riemann.serve`` on a free port, sends ``--requests`` well-formed clouds
from ``--clients`` concurrent clients and then the malformed requests of
:data:`MALFORMED`, and writes latency percentiles and status counts to
``results/bench/server.md``. The tests drive the same functions with fewer requests.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import requests

from riemann.files import write_text


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def running_server(
    checkpoints: dict[str, str], port: int, timeout: float = 120
) -> Iterator[subprocess.Popen]:
    """``python -m riemann.serve`` on ``port``, once its health endpoint answers; stopped on
    leaving, killed if it does not stop within 30 s, whatever raised meanwhile."""
    args = [f"{s}={p}" for s, p in checkpoints.items()]
    proc = subprocess.Popen(
        [sys.executable, "-m", "riemann.serve", "--checkpoints", *args, "--port", str(port)],
        env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])},
    )
    try:
        _wait_for_health(proc, port, timeout)
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _wait_for_health(proc: subprocess.Popen, port: int, timeout: float) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the server exited with status {proc.returncode}")
        try:
            if requests.get(f"http://127.0.0.1:{port}/health", timeout=1).ok:
                return
        except requests.ConnectionError:
            time.sleep(0.5)
    raise TimeoutError(f"the server did not answer on port {port} within {timeout} s")


def scene(seed: int, points: int = 8192) -> dict:
    """A table-top cloud (a plane and a box) as the request body."""
    rng = np.random.default_rng(seed)
    table = np.c_[rng.uniform(-0.5, 0.5, (points // 2, 2)), np.zeros(points // 2)]
    box = rng.uniform([0.1, -0.1, 0.0], [0.25, 0.05, 0.15], (points - points // 2, 3))
    xyz = np.concatenate([table, box])
    return {"xyz": xyz.round(5).tolist(), "rgb": rng.uniform(0, 1, xyz.shape).round(3).tolist()}


_CLOUD = [[0.01 * i, 0.0, 0.0] for i in range(100)]  # a valid cloud, for the hand's fields
MALFORMED: dict[str, object] = {
    "not JSON": b"{not json",
    "not a cloud (a string)": "hello",
    "a list, not an object": [1, 2, 3],
    "no xyz": {"rgb": [[0, 0, 0]]},
    "xyz not a list": {"xyz": 5},
    "wrong shape (2 columns)": {"xyz": [[0.0, 0.0]] * 100},
    "wrong shape (ragged)": {"xyz": [[0.0, 0.0, 0.0], [1.0]]},
    "empty": {"xyz": []},
    "NaN": {"xyz": [[float("nan"), 0.0, 0.0]] * 100},
    "infinite": {"xyz": [[1e400, 0.0, 0.0]] * 100},
    "strings in xyz": {"xyz": [["a", "b", "c"]] * 100},
    "rgb of another length": {"xyz": [[0.0, 0.0, 0.0]] * 100, "rgb": [[0.0, 0.0, 0.0]] * 3},
    "rgb negative": {"xyz": [[0.0, 0.0, 0.0]] * 100, "rgb": [[-1.0, 0.0, 0.0]] * 100},
    "too few points": {"xyz": [[0.0, 0.0, 0.0]] * 2},
    "huge": {"xyz": [[0.0, 0.0, 0.0]] * 600_000},
    "unknown stage": ("no_such_stage", {"xyz": [[0.0, 0.0, 0.0]] * 100}),
    "wrong method (GET)": ("GET", None),
    "a number": 42,
    "null": None,
    "xyz of nulls": {"xyz": [[None, None, None]] * 100},
    "tcp_pose not rigid": {"xyz": _CLOUD, "tcp_pose": (2 * np.eye(4)).tolist()},
    "tcp_pose ragged": {"xyz": _CLOUD, "tcp_pose": [[1.0, 0.0], [0.0]]},
    "hand_mask of another length": {
        "xyz": _CLOUD,
        "tcp_pose": np.eye(4).tolist(),
        "hand_mask": [True] * 3,
    },
    "hand_mask without tcp_pose": {"xyz": _CLOUD, "hand_mask": [False] * 100},
    "a misspelt field (tcp_pos)": {"xyz": _CLOUD, "tcp_pos": np.eye(4).tolist()},
}


def _send_malformed(url: str, stage: str, body) -> int:
    if isinstance(body, tuple) and body[0] == "GET":
        return requests.get(f"{url}/predict/{stage}", timeout=60).status_code
    if isinstance(body, tuple):
        stage, body = body
    if isinstance(body, bytes):
        r = requests.post(
            f"{url}/predict/{stage}",
            data=body,
            timeout=60,
            headers={"content-type": "application/json"},
        )
    else:
        data = json.dumps(body, allow_nan=True)
        r = requests.post(
            f"{url}/predict/{stage}",
            data=data,
            timeout=60,
            headers={"content-type": "application/json"},
        )
    return r.status_code


def drive(url: str, stage: str, requests_total: int, clients: int) -> dict:
    """``requests_total`` well-formed requests from ``clients`` threads, then the malformed
    ones; latencies (s, after one warm-up request), failures and the malformed requests'
    status codes."""
    bodies = [json.dumps(scene(i)) for i in range(8)]

    def one(i: int) -> tuple[float, int, float]:
        t0 = time.perf_counter()
        r = requests.post(
            f"{url}/predict/{stage}",
            data=bodies[i % len(bodies)],
            timeout=300,
            headers={"content-type": "application/json"},
        )
        ok = r.status_code == 200 and len(r.json()["pose"]) == 4
        return time.perf_counter() - t0, 0 if ok else 1, r.json()["seconds"] if ok else math.nan

    one(0)  # warm-up: the first call builds or loads the fused kernel
    t0 = time.perf_counter()
    with ThreadPoolExecutor(clients) as pool:
        results = list(pool.map(one, range(requests_total)))
    wall = time.perf_counter() - t0
    latencies = [r[0] for r in results]
    malformed = {name: _send_malformed(url, stage, body) for name, body in MALFORMED.items()}
    health = requests.get(f"{url}/health", timeout=10).ok
    return {
        "requests": requests_total,
        "clients": clients,
        "failed": sum(r[1] for r in results),
        "p50_s": float(np.percentile(latencies, 50)),
        "p99_s": float(np.percentile(latencies, 99)),
        "predict_s_median": float(np.nanmedian([r[2] for r in results])),
        "throughput_per_s": requests_total / wall,
        "malformed": malformed,
        "alive_after": health,
    }


def report(result: dict, checkpoint: str) -> str:
    rows = "\n".join(f"| {name} | {code} |" for name, code in result["malformed"].items())
    return (
        "# The predict server under load (loopback)\n\n"
        f"Made by `python -m riemann.bench.server` with `{checkpoint}` (8192-point scenes): "
        f"{result['requests']} requests from {result['clients']} concurrent clients, one "
        "inference at a time per model.\n\n"
        f"- failed requests: {result['failed']}\n"
        f"- latency p50 {result['p50_s']:.3f} s, p99 {result['p99_s']:.3f} s (queueing "
        f"included); the policy's own time per request, median "
        f"{result['predict_s_median']:.3f} s\n"
        f"- throughput {result['throughput_per_s']:.2f} requests/s\n"
        f"- server alive after the malformed requests: {result['alive_after']}\n\n"
        "| malformed request | status |\n|---|---|\n" + rows + "\n"
    )


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(
        prog="python -m riemann.bench.server", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--checkpoint", default="results/checkpoints/mug_on_rack/pick.ckpt")
    ap.add_argument("--stage", default="pick")
    ap.add_argument("--requests", type=int, default=200)
    ap.add_argument("--clients", type=int, default=4)
    ap.add_argument("--out", type=Path, default=Path("results/bench/server.md"))
    args = ap.parse_args(argv)
    port = free_port()
    with running_server({args.stage: args.checkpoint}, port):
        result = drive(f"http://127.0.0.1:{port}", args.stage, args.requests, args.clients)
    text = report(result, args.checkpoint)
    write_text(args.out, text)
    print(text)
    return result


if __name__ == "__main__":
    main()
