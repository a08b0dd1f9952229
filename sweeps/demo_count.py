"""Paper Figure 5: the number of demonstrations, 1 to 20, on mug_on_rack, tested on NP.

Every cell validates on the same 5 simulated episodes (seeds 20-24) and trains on the
first n of seeds 0-19. ``python sweeps/demo_count.py [--quick]``.
"""

from riemann.experiments.sweep import main, physics_sweep, synthetic_sweep


def demos(p: dict) -> list[str]:
    return [f"--data.episodes={p['demos']}"]


def full(args):
    return physics_sweep(
        "demo_count",
        "mug_on_rack",
        {"demos": [1, 2, 5, 10, 20]},
        lambda p: {},
        # 25 simulated episodes: the first 20 to train on, the last 5 (20 %) to validate.
        fit_args=lambda p: ["--data.simulated_episodes=25", "--data.val_fraction=0.2", *demos(p)],
        settings=("NP",),
        episodes=args.episodes,
        description=__doc__.split("\n\n")[0],
    )


def quick(args):
    return synthetic_sweep(
        "demo_count_quick",
        {"demos": [2, 4]},
        lambda p: {},
        fit_args=demos,
    )


if __name__ == "__main__":
    main("demo_count", __doc__.split("\n\n")[0], full, quick)
