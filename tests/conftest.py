"""Shared fixtures: tiny configurations built once, CPU only, outputs under tmp_path."""

from __future__ import annotations

import os

import pytest
import torch

os.environ.setdefault("WANDB_MODE", "offline")
# At most 2 threads (this is a 2-core CI machine); OMP_NUM_THREADS wins when set, so
# that two test processes can share the cores without oversubscribing them.
torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS") or max(1, min(2, os.cpu_count() or 1))))


@pytest.fixture
def generator() -> torch.Generator:
    return torch.Generator().manual_seed(1234)


@pytest.fixture(scope="session")
def synthetic_root(tmp_path_factory):
    """A data root with 6 synthetic training episodes (seeds 0..5)."""
    from riemann.data.demo import demo_dir
    from riemann.data.synthetic import STAGE, TASK, write_synthetic_demos

    root = tmp_path_factory.mktemp("data")
    write_synthetic_demos(demo_dir(root, TASK, STAGE, "T"), range(6), num_points=256)
    return root
