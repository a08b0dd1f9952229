"""The training data pipeline: the same pre-processing as inference, re-sampling when augmenting."""

from __future__ import annotations

import numpy as np
import torch

from riemann.data.augment import ColorAugmentation
from riemann.data.datamodule import DemoDataset
from riemann.data.pointcloud import PreprocessConfig, preprocess_cloud
from riemann.data.synthetic import synthetic_demo

BUDGET = PreprocessConfig(max_points=128)


def _demo():
    return synthetic_demo(seed=3, num_points=512)


def test_without_augmentation_a_sample_is_what_inference_sees():
    demo = _demo()
    item = DemoDataset([demo], BUDGET, augment=None)[0]
    xyz, rgb = preprocess_cloud(demo.xyz, demo.rgb, BUDGET)
    np.testing.assert_array_equal(item["xyz"].numpy(), xyz)
    np.testing.assert_array_equal(item["rgb"].numpy(), rgb)
    np.testing.assert_array_equal(item["pose"].numpy(), demo.pose)


def test_augmentation_draws_new_samples_of_the_same_surfaces():
    demo = _demo()
    dataset = DemoDataset([demo], BUDGET, augment=ColorAugmentation())
    torch.manual_seed(0)
    a, b = dataset[0]["xyz"].numpy(), dataset[0]["xyz"].numpy()
    assert a.shape == b.shape == (128, 3)
    stored = {tuple(p) for p in demo.xyz.tolist()}
    assert all(tuple(p) in stored for p in a.tolist() + b.tolist())
    shared = len({tuple(p) for p in a.tolist()} & {tuple(p) for p in b.tolist()})
    assert shared < 0.9 * len(a), "two draws gave (almost) the same points"


def test_the_data_layer_and_the_simulator_import_without_the_network_package():
    import subprocess
    import sys

    code = (
        "import sys, riemann.data.datamodule, riemann.sim, riemann.demos\n"
        "print(sorted(m for m in sys.modules if m.startswith(('riemann.nn', 'e3nn', "
        "'riemann.policy'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
