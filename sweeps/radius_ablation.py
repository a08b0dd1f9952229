"""Paper Table 5: the ROI radius r1 x the pooling radius r2 on mug_on_rack, all five
settings.

The paper's grid is r1 in {0.05, 0.10, 0.16, 0.22, 0.28} m for a mug whose longest side is
about 0.22 m; r1 is a fraction of the object, so ours is that grid scaled by our training
mug's longest side over 0.22 m (rounded to the centimetre). r2 pools psi2's fields near
the grasp on 1 cm voxels whatever the mug's size, so it keeps the paper's {0.01, 0.02,
0.04} m. ``python sweeps/radius_ablation.py [--quick] [--storage URL] [--workers N]``.
"""

from riemann.assets import TRAIN_MUGS
from riemann.assets.mug import longest_side
from riemann.experiments.sweep import main, physics_sweep, synthetic_sweep

PAPER_R1 = (0.05, 0.10, 0.16, 0.22, 0.28)
PAPER_MUG = 0.22  # metres, the longest side of the paper's mug
R2 = (0.01, 0.02, 0.04)


def scaled_r1() -> list[float]:
    scale = longest_side(TRAIN_MUGS["blue"]) / PAPER_MUG
    return [round(r * scale, 2) for r in PAPER_R1]


def radii(p: dict) -> dict:
    return {"r1": p["r1"], "r2": p["r2"]}


def full(args):
    return physics_sweep(
        "radius_ablation",
        "mug_on_rack",
        {"r1": scaled_r1(), "r2": list(R2)},
        radii,
        episodes=args.episodes,
        description=__doc__.split("\n\n")[0],
    )


def quick(args):
    return synthetic_sweep(
        "radius_ablation_quick",
        {"r1": [0.03, 0.06], "r2": [0.03]},
        radii,
    )


if __name__ == "__main__":
    main("radius_ablation", __doc__.split("\n\n")[0], full, quick)
