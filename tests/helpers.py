"""Small test utilities shared across test modules."""

from __future__ import annotations

import contextlib

import torch


@contextlib.contextmanager
def float64_default():
    """Build modules in float64, so that constants they bake in are float64 too."""
    old = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    try:
        yield
    finally:
        torch.set_default_dtype(old)
