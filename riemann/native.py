"""The project's C++ extensions, built on first use with ``torch.utils.cpp_extension``.

Each extension is one source file, built once per machine (ninja and a C++ compiler; under
a minute) and cached under ``$TORCH_EXTENSIONS_DIR`` (by default
``~/.cache/torch_extensions``), per torch and Python version. The build is tuned to the CPU
it runs on (``-march=native``), so the cache entry is named after the CPU's instruction
sets. Where it cannot be built, :func:`load` warns and returns None, and the caller keeps
its pure Python path.
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
import warnings
from pathlib import Path
from types import ModuleType

import torch

HEADERS = Path(__file__).with_name("csrc")  # headers shared by several extensions

FLAGS = (
    "-O3",
    "-march=native",
    "-mprefer-vector-width=512",
    "-fno-trapping-math",  # lets comparisons in loops vectorise (if-conversion)
    "-fopenmp",
)


def cpu_tag() -> str:
    """A short hash of the CPU's instruction-set flags, so that a shared cache never hands
    a build tuned for one CPU to another."""
    try:
        flags = next(
            line
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("flags")
        )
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


def headers_tag(headers: tuple[str, ...]) -> str:
    """A short hash of the shared headers a source includes: torch rebuilds an extension
    when its source changes, not when a header does, so the header's text names the build."""
    text = b"".join((HEADERS / h).read_bytes() for h in headers)
    return hashlib.sha1(text).hexdigest()[:8]


def load(
    name: str,
    source: Path,
    what: str,
    fallback: str,
    extra_flags: tuple[str, ...] = (),
    headers: tuple[str, ...] = (),
) -> ModuleType | None:
    """The extension ``name`` built from ``source`` (which may include ``headers`` of
    ``riemann/csrc``), or None with a warning that says ``what`` could not be built and
    that ``fallback`` runs instead."""
    from torch.utils import cpp_extension

    name = f"{name}_{cpu_tag()}" + (f"_{headers_tag(headers)}" if headers else "")
    root = os.environ.get("TORCH_EXTENSIONS_DIR") or cpp_extension.get_default_build_root()
    python = "{}{}".format(*sys.version_info[:2])
    build = Path(root) / f"riemann-torch{torch.__version__}-py{python}" / name
    try:
        build.mkdir(parents=True, exist_ok=True)
        clear_stale_lock(build)
        if not any(build.glob("*.so")):  # the first use on this machine: say why it waits
            print(f"riemann: building {what} for this CPU (once)", file=sys.stderr, flush=True)
        return cpp_extension.load(
            name=name,
            sources=[str(source)],
            build_directory=str(build),
            extra_cflags=[*FLAGS, *extra_flags],
            extra_include_paths=[str(HEADERS)],
            extra_ldflags=["-fopenmp"],
        )
    except (OSError, RuntimeError, ImportError) as error:  # no compiler, ninja or headers
        warnings.warn(f"riemann: {what} could not be built ({error}); {fallback}", stacklevel=3)
        return None
