"""Paper Table 6: the shipped mug_on_rack policy (``results/checkpoints/mug_on_rack/``) on
deformed mugs (original, flat, tall, fat, new; the longest side kept), in setting NP,
without retraining. ``python sweeps/deformation.py [--quick]``.
"""

from riemann.experiments.sweep import main, physics_sweep, synthetic_sweep

MUGS = ["original", "flat", "tall", "fat", "new"]


def full(args):
    return physics_sweep(
        "deformation",
        "mug_on_rack",
        {"mug": MUGS},
        lambda p: {},
        settings=("NP",),
        episodes=args.episodes,
        train=False,
        env_options=lambda p: {"instance": p["mug"]},
        description=__doc__.split("\n\n")[0],
    )


def quick(args):
    # The synthetic fixture has one mug: the quick run checks the machinery on two seeds.
    return synthetic_sweep(
        "deformation_quick",
        {"seed": [0, 1]},
        lambda p: {},
        fit_args=lambda p: [f"--seed_everything={p['seed']}"],
    )


if __name__ == "__main__":
    main("deformation", __doc__.split("\n\n")[0], full, quick)
