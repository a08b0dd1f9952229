"""The fused C++ inference kernel of the SO(2) attention layers (``csrc/so2_attention.cpp``).

The PyTorch path of :func:`riemann.nn.so2.edge_attention` runs each step (gather,
rotations, radial scaling, SO(2) maps, attention) as a tensor operation over a run of
edges, so every step streams its operands through memory. The kernel does all of them for
one node's incoming edges while they stay in cache, and splits nodes between threads.
It has no backward: layers use it for inference only (:class:`SO2Backbone` decides).

It is built on first use with ``torch.utils.cpp_extension`` (ninja and a C++ compiler; about
40 s, then cached under ``$TORCH_EXTENSIONS_DIR``, by default ``~/.cache/torch_extensions``,
per torch and Python version).
The build is tuned to the CPU it runs on (``-march=native``), so the cache entry is named
after the CPU's instruction sets. Where it cannot be built, the layers keep the PyTorch path
and a warning says why. ``RIEMANN_FUSED=0`` turns it off.
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
import warnings
from functools import cache
from pathlib import Path
from types import ModuleType

import torch

from riemann.nn.wigner import frame_constants

SOURCE = Path(__file__).with_name("csrc") / "so2_attention.cpp"
LANES = 16  # slots per block of edges in the kernel


def _cpu_tag() -> str:
    """A short hash of the CPU's instruction-set flags, so that a shared cache never hands
    a build tuned for one CPU to another."""
    try:
        flags = next(line for line in Path("/proc/cpuinfo").read_text().splitlines()
                     if line.startswith("flags"))
    except (OSError, StopIteration):
        flags = "unknown"
    return hashlib.sha1(flags.encode()).hexdigest()[:8]


def clear_stale_lock(directory: Path, max_age_s: float = 600.0) -> bool:
    """Remove the build lock a killed build left behind (torch would wait on it forever; a
    build takes under a minute). Returns whether there was one."""
    lock = directory / "lock"
    try:
        stale = time.time() - lock.stat().st_mtime > max_age_s
    except FileNotFoundError:
        return False
    if stale:
        lock.unlink(missing_ok=True)
    return stale


@cache
def kernel() -> ModuleType | None:
    """The compiled extension, or None (with a warning) where it cannot be built."""
    if os.environ.get("RIEMANN_FUSED", "1") == "0":
        return None
    from torch.utils import cpp_extension

    name = f"riemann_so2_attention_{_cpu_tag()}"
    root = os.environ.get("TORCH_EXTENSIONS_DIR") or cpp_extension.get_default_build_root()
    python = "{}{}".format(*sys.version_info[:2])
    build = Path(root) / f"riemann-torch{torch.__version__}-py{python}" / name
    try:
        build.mkdir(parents=True, exist_ok=True)
        clear_stale_lock(build)
        if not any(build.glob("*.so")):  # the first use on this machine: say why it waits
            print("riemann: building the fused so2 kernel for this CPU (once, about 40 s)",
                  file=sys.stderr, flush=True)
        return cpp_extension.load(
            name=name,
            sources=[str(SOURCE)],
            build_directory=str(build),
            extra_cflags=["-O3", "-march=native", "-mprefer-vector-width=512",
                          "-ffp-contract=fast", "-fopenmp"],
            extra_ldflags=["-fopenmp"],
        )
    except (OSError, RuntimeError, ImportError) as error:  # no compiler, ninja or headers
        warnings.warn(f"riemann: the fused SO(2) kernel could not be built ({error}); "
                      "inference uses the PyTorch path", stacklevel=2)
        return None


@cache
def _sparse_j(lmax: int, dtype: torch.dtype) -> tuple[torch.Tensor, ...]:
    """CSR (row pointers, columns, values) of ``J`` and of ``J^T`` (order-major)."""
    J = frame_constants(lmax)[0]
    out = []
    for m in (J, J.T):
        rows, cols = torch.nonzero(m, as_tuple=True)
        ptr = torch.zeros(m.shape[0] + 1, dtype=torch.long)
        ptr[1:] = torch.bincount(rows, minlength=m.shape[0]).cumsum(0)
        out += [ptr, cols.contiguous(), m[rows, cols].to(dtype)]
    return tuple(out)


def so2_attention(
    x: torch.Tensor, q: torch.Tensor, ptr: torch.Tensor, src: torch.Tensor,
    vec: torch.Tensor, emb: torch.Tensor, envelope: torch.Tensor,
    radial: tuple[torch.Tensor, ...], radial_row: torch.Tensor, w0: torch.Tensor,
    blocks: tuple[torch.Tensor, ...], partner: torch.Tensor, order: torch.Tensor, *,
    channels: int, heads: int, gates: int, lmax: int, l_in: int, logit_scale: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One layer's attention sums for every node: ``x`` (N_src, K_in C) and ``q`` (N, K C)
    in order-major (coefficient, channel) layout; each node's edges in blocks of LANES
    slots, its blocks ``ptr[n]:ptr[n + 1]``, with ``src``, ``vec``, ``emb`` and
    ``envelope`` block by block (:class:`riemann.nn.so2.EdgeBlocks`); ``partner`` and
    ``order`` the (l, -m) row and the signed m of each order-major row; ``radial`` the radial
    MLP's (w1, b1, w2, b2, w3, b3) and ``radial_row`` (K_in C,) its output row for each
    input entry; ``w0`` and ``blocks`` the SO(2) maps (:class:`riemann.nn.so2.ConvMaps`).
    Returns (N, K C) message sums and (N, G) gate sums, as
    :func:`riemann.nn.so2.edge_attention` does."""
    module = kernel()
    if module is None:
        raise RuntimeError("the fused SO(2) kernel is not available (see riemann.nn.fused)")
    j = _sparse_j(lmax, x.dtype)
    return tuple(module.so2_attention(
        x, q, ptr, src, vec, emb, envelope, list(radial), radial_row, w0, list(blocks),
        partner, order, *j, channels, heads, gates, lmax, l_in, logit_scale,
    ))
