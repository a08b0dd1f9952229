"""The paper's own numbers (RiEMann and PerAct rows of Tables 1-3), for side-by-side columns.

They come from the authors' simulator, not ours: a reference, not the same experiment.
"""

from __future__ import annotations

SETTINGS = ("T", "NI", "NP", "DO", "ALL")


def _per_setting(*values: float) -> dict[str, float]:
    """One row of a paper table, keyed by setting in the paper's column order."""
    return dict(zip(SETTINGS, values, strict=True))


SUCCESS: dict[str, dict[str, float]] = {
    "mug_on_rack": _per_setting(1.00, 0.90, 0.95, 1.00, 0.85),
    "plane_on_shelf": _per_setting(1.00, 0.90, 1.00, 1.00, 0.90),
    "turn_faucet": _per_setting(1.00, 0.75, 1.00, 1.00, 0.65),
}

GEODESIC: dict[str, dict[str, float]] = {
    "mug_on_rack": _per_setting(0.053, 0.066, 0.069, 0.056, 0.068),
    "plane_on_shelf": _per_setting(0.101, 0.120, 0.117, 0.099, 0.122),
    "turn_faucet": _per_setting(0.079, 0.159, 0.098, 0.082, 0.197),
}

# PerAct (trained with data augmentation): the paper's non-equivariant row, beside which
# our PointNet++ baseline is reported.
PERACT_SUCCESS: dict[str, dict[str, float]] = {
    "mug_on_rack": _per_setting(0.85, 0.00, 0.70, 0.00, 0.00),
    "plane_on_shelf": _per_setting(0.90, 0.00, 0.80, 0.00, 0.00),
    "turn_faucet": _per_setting(0.45, 0.00, 0.50, 0.00, 0.00),
}

PERACT_GEODESIC: dict[str, dict[str, float]] = {
    "mug_on_rack": _per_setting(0.393, 4.086, 0.698, 4.166, 4.375),
    "plane_on_shelf": _per_setting(0.431, 4.806, 0.469, 4.752, 4.993),
    "turn_faucet": _per_setting(0.457, 4.365, 0.382, 4.218, 4.039),
}

# Which of the paper's rows each of our policies is compared with: (name, success, D_geo).
COMPARED_ROW: dict[str, tuple[str, dict, dict]] = {
    "riemann": ("RiEMann", SUCCESS, GEODESIC),
    "riemann-network": ("RiEMann", SUCCESS, GEODESIC),
    "pointnet2": ("PerAct", PERACT_SUCCESS, PERACT_GEODESIC),
}

PREDICT_SECONDS = 0.19  # Table 3, on an NVIDIA A40
TRAINING_MEMORY_GB = 11.0
