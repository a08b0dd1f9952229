"""Success intervals and failure counts against hand-computed values."""

from __future__ import annotations

import math

import pytest

from riemann.metrics import count_failures, failure_kind, summary, wilson_interval


@pytest.mark.parametrize(
    ("successes", "n", "low", "high"),
    [
        # p = 0.8, n = 10, z = 1.96: centre (0.8 + 0.19207) / 1.38415 = 0.71680, half-width
        # 1.96 * sqrt(0.016 + 0.0096) / 1.38415 = 0.22657.
        (8, 10, 0.4902, 0.9433),
        (0, 20, 0.0, 0.1611),  # z^2 / (n + z^2) = 3.8415 / 23.8415
        (20, 20, 0.8389, 1.0),
        (10, 20, 0.2993, 0.7007),
    ],
)
def test_wilson_interval_matches_hand_computed_values(successes, n, low, high):
    lo, hi = wilson_interval(successes, n)
    assert lo == pytest.approx(low, abs=1e-4) and hi == pytest.approx(high, abs=1e-4)


def test_wilson_interval_rejects_impossible_counts():
    with pytest.raises(ValueError, match="at least one trial"):
        wilson_interval(0, 0)
    with pytest.raises(ValueError, match="successes must lie in 0..5"):
        wilson_interval(6, 5)


def test_failure_reasons_are_counted_without_their_numbers():
    reasons = [
        "pick: missed grasp: the object rose 1.2 cm, not with the hand",
        "pick: missed grasp: the object rose 0.3 cm, not with the hand",
        "place: fell off: the mug does not hang on the top peg",
    ]
    assert failure_kind(reasons[0]) == "pick: missed grasp"
    assert count_failures(reasons) == {"pick: missed grasp": 2, "place: fell off": 1}


def test_summary_of_values_and_of_none():
    assert summary([1.0, 2.0, 6.0]) == {"mean": 3.0, "median": 2.0, "n": 3}
    empty = summary([])
    assert empty["n"] == 0 and math.isnan(empty["mean"])
