"""Can so2 learn what tp learns? Same local regression task, same budget, both backbones.

Target per point: a scalar (sum of neighbours' green) and a vector (red-weighted sum of
neighbour offsets), within the graph's radius. 300 Adam steps on 8 clouds, relative test
MSE on 4 held-out clouds. ``python -m riemann.bench.parity`` prints the two lines and
writes them to ``results/bench/parity_check.txt``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from riemann.files import write_text
from riemann.nn import BackboneConfig, build_backbone, radius_graph

CONFIG = BackboneConfig(layers=2, max_degree=2, channels=8, radius=0.12, max_neighbors=16)


def clouds(count: int, seed: int, n: int = 120):
    g = torch.Generator().manual_seed(seed)
    pos = torch.rand(count * n, 3, generator=g) * 0.4
    rgb = torch.rand(count * n, 3, generator=g)
    batch = torch.arange(count).repeat_interleave(n)
    graph = radius_graph(pos, CONFIG.radius, CONFIG.max_neighbors, batch)
    vector = (
        torch.zeros(len(pos), 3).index_add_(0, graph.dst, (rgb[graph.src, :1] - 0.5) * graph.vec)
        / 0.05
    )
    scalar = torch.zeros(len(pos)).index_add_(0, graph.dst, rgb[graph.src, 1]) / 8
    feats = torch.cat([rgb, torch.ones(len(pos), 1)], 1)
    return pos, feats, batch, torch.cat([scalar[:, None], vector], 1)


def train_and_test(name: str, steps: int = 300) -> str:
    """Train backbone ``name`` on the task; one line with its train and test errors."""
    train, test = clouds(8, seed=0), clouds(4, seed=1)
    torch.manual_seed(0)
    net = build_backbone(name, "4x0e", "1x0e + 1x1e", CONFIG)
    opt = torch.optim.Adam(net.parameters(), lr=5e-3)
    start = time.process_time()
    for _ in range(steps):
        pos, feats, batch, target = train
        loss = (net(pos, feats, batch) - target).square().mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        pos, feats, batch, target = test
        rel = ((net(pos, feats, batch) - target).square().mean() / target.square().mean()).item()
    return (
        f"{name}: train MSE {loss.item():.4f}, test relative MSE {rel:.4f}, "
        f"CPU {time.process_time() - start:.0f} s"
    )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        prog="python -m riemann.bench.parity", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--out", type=Path, default=Path("results/bench/parity_check.txt"))
    out = ap.parse_args(argv).out
    torch.set_num_threads(1)
    lines = ["# python -m riemann.bench.parity  (1 thread)"]
    for name in ("tp", "so2"):
        lines.append(train_and_test(name))
        print(lines[-1], flush=True)
    write_text(out, "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
