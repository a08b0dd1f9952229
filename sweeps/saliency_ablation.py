"""Paper Figure 5: with and without the saliency network phi, on mug_on_rack, tested on NP.

Without phi, psi1 and psi2 see the whole cloud: r1 covers the 2 m crop cube (3.5 m is more
than its diagonal), so phi's point no longer chooses anything. ``python
sweeps/saliency_ablation.py [--quick]``.
"""

from riemann.experiments.sweep import main, physics_sweep, synthetic_sweep

WHOLE_CLOUD = 3.5  # metres: an ROI radius beyond the crop cube's diagonal


def roi(p: dict) -> dict:
    return {} if p["saliency"] else {"r1": WHOLE_CLOUD}


def full(args):
    return physics_sweep(
        "saliency_ablation",
        "mug_on_rack",
        {"saliency": [True, False]},
        roi,
        settings=("NP",),
        episodes=args.episodes,
        description=__doc__.split("\n\n")[0],
    )


def quick(args):
    return synthetic_sweep(
        "saliency_ablation_quick",
        {"saliency": [True, False]},
        roi,
    )


if __name__ == "__main__":
    main("saliency_ablation", __doc__.split("\n\n")[0], full, quick)
