"""How the so2 layers run: one settings object, never a change in what they compute.

Every setting gives the same outputs, to rounding: the fused CPU kernel or the PyTorch
path, compiled or eager, recomputed in the backward pass or kept, runs of any size. Each
so2 backbone holds one :class:`Execution`; :func:`riemann.nn.so2.set_execution` changes it
for every so2 backbone of a module (a policy, say).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Execution:
    """``fused``: training and inference on the CPU through the C++ kernel
    (:mod:`riemann.nn.so2.kernel`) where it builds, forward and backward. Its backward
    pass recomputes each block of edges' messages and keeps nothing per edge (the
    softmax's peak and normaliser and the pooled order-0 inputs per node and head). A
    sim-preset training step runs about 2.3x faster than on the PyTorch path, the paper
    preset's 2.8x (``python -m riemann.bench --sections training``).

    ``compiled``: the PyTorch path's per-edge work through ``torch.compile`` (other
    devices, or where the kernel is off): that path 1.6x faster at the paper preset
    (``--sections compile``), after up to a minute of compilation on the first call, with a
    C++ compiler at run time.

    ``recompute``: the PyTorch path keeps none of the per-edge intermediates and
    recomputes them, one run at a time, in the backward pass: more time, and one run's
    intermediates instead of about 9 kB per edge and layer at degree 4, 8 channels.

    ``edges_per_run``: slots per run of the PyTorch path at degree 4 (lower degrees take
    proportionally more, the same bytes); 1024 keeps a run's intermediates in cache
    (``--sections chunks``).
    """

    fused: bool = True
    compiled: bool = False
    recompute: bool = False
    edges_per_run: int = 1024

    def __post_init__(self) -> None:
        if self.edges_per_run < 1:
            raise ValueError(f"edges_per_run must be >= 1, got {self.edges_per_run}")
