"""The paper's own numbers (RiEMann and PerAct rows of Tables 1-3), for side-by-side columns.

They come from the authors' simulator, not ours: a reference, not the same experiment.
"""

from __future__ import annotations

SETTINGS = ("T", "NI", "NP", "DO", "ALL")

SUCCESS: dict[str, dict[str, float]] = {
    "mug_on_rack": dict(zip(SETTINGS, (1.00, 0.90, 0.95, 1.00, 0.85), strict=True)),
    "plane_on_shelf": dict(zip(SETTINGS, (1.00, 0.90, 1.00, 1.00, 0.90), strict=True)),
    "turn_faucet": dict(zip(SETTINGS, (1.00, 0.75, 1.00, 1.00, 0.65), strict=True)),
}

GEODESIC: dict[str, dict[str, float]] = {
    "mug_on_rack": dict(zip(SETTINGS, (0.053, 0.066, 0.069, 0.056, 0.068), strict=True)),
    "plane_on_shelf": dict(zip(SETTINGS, (0.101, 0.120, 0.117, 0.099, 0.122), strict=True)),
    "turn_faucet": dict(zip(SETTINGS, (0.079, 0.159, 0.098, 0.082, 0.197), strict=True)),
}

# PerAct (trained with data augmentation): the paper's non-equivariant row, beside which
# our PointNet++ baseline is reported.
PERACT_SUCCESS: dict[str, dict[str, float]] = {
    "mug_on_rack": dict(zip(SETTINGS, (0.85, 0.00, 0.70, 0.00, 0.00), strict=True)),
    "plane_on_shelf": dict(zip(SETTINGS, (0.90, 0.00, 0.80, 0.00, 0.00), strict=True)),
    "turn_faucet": dict(zip(SETTINGS, (0.45, 0.00, 0.50, 0.00, 0.00), strict=True)),
}

PERACT_GEODESIC: dict[str, dict[str, float]] = {
    "mug_on_rack": dict(zip(SETTINGS, (0.393, 4.086, 0.698, 4.166, 4.375), strict=True)),
    "plane_on_shelf": dict(zip(SETTINGS, (0.431, 4.806, 0.469, 4.752, 4.993), strict=True)),
    "turn_faucet": dict(zip(SETTINGS, (0.457, 4.365, 0.382, 4.218, 4.039), strict=True)),
}

# Which of the paper's rows each of our policies is compared with: (name, success, D_geo).
COMPARED_ROW: dict[str, tuple[str, dict, dict]] = {
    "riemann": ("RiEMann", SUCCESS, GEODESIC),
    "pointnet2": ("PerAct", PERACT_SUCCESS, PERACT_GEODESIC),
}

PREDICT_SECONDS = 0.19  # Table 3, on an NVIDIA A40
TRAINING_MEMORY_GB = 11.0
