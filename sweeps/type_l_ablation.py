"""Paper Figure 5: the maximum type-l (degree) of the three networks, 1 to 4, on
mug_on_rack, tested on NP. ``python sweeps/type_l_ablation.py [--quick] [--storage URL]``.
"""

from riemann.experiments.sweep import main, physics_sweep, synthetic_sweep


def degree(p: dict) -> dict:
    return {
        net: {"max_degree": p["max_degree"]} for net in ("saliency", "translation", "orientation")
    }


def full(args):
    return physics_sweep(
        "type_l_ablation",
        "mug_on_rack",
        {"max_degree": [1, 2, 3, 4]},
        degree,
        settings=("NP",),
        episodes=args.episodes,
        description=__doc__.split("\n\n")[0],
    )


def quick(args):
    return synthetic_sweep(
        "type_l_ablation_quick",
        {"max_degree": [1, 2]},
        degree,
    )


if __name__ == "__main__":
    main("type_l_ablation", __doc__.split("\n\n")[0], full, quick)
