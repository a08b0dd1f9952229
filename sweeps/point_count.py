"""Paper Figure 5: the point budget of the model's cloud, 1024 to 8192 points of the 1 cm
voxel grid, on mug_on_rack, tested on NP. ``python sweeps/point_count.py [--quick]``.
"""

from riemann.experiments.sweep import main, physics_sweep, synthetic_sweep


def budget(p: dict) -> dict:
    return {"preprocess": {"max_points": p["points"]}}


def full(args):
    return physics_sweep(
        "point_count",
        "mug_on_rack",
        {"points": [1024, 2048, 4096, 8192]},
        budget,
        settings=("NP",),
        episodes=args.episodes,
        description=__doc__.split("\n\n")[0],
    )


def quick(args):
    return synthetic_sweep(
        "point_count_quick",
        {"points": [512, 1024]},
        budget,
    )


if __name__ == "__main__":
    main("point_count", __doc__.split("\n\n")[0], full, quick)
