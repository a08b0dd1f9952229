"""Aggregates of evaluation episodes: success rates with Wilson intervals, error summaries."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence

import numpy as np

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default).

    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or n
    successes, which is where few-episode success rates of a good policy live.
    """
    if n <= 0:
        raise ValueError(f"need at least one trial, got n={n}")
    if not 0 <= successes <= n:
        raise ValueError(f"successes must lie in 0..{n}, got {successes}")
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def summary(values: Sequence[float]) -> dict[str, float | int]:
    """Mean, median and count of ``values`` (NaN mean and median when empty)."""
    if len(values) == 0:
        return {"mean": float("nan"), "median": float("nan"), "n": 0}
    return {"mean": float(np.mean(values)), "median": float(np.median(values)), "n": len(values)}


def failure_kind(reason: str) -> str:
    """A failure reason without its numbers: ``"pick: missed grasp: the object rose 1.2
    cm"`` -> ``"pick: missed grasp"``, so that reasons can be counted."""
    return ":".join(reason.split(":")[:2]).strip()


def count_failures(reasons: Sequence[str]) -> dict[str, int]:
    """How often each :func:`failure_kind` occurred, most frequent first."""
    return dict(Counter(failure_kind(r) for r in reasons).most_common())
