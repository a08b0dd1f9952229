"""Test-time turns: the shipped plane_on_shelf policy with each stage's first prediction
averaged over 1, 2, 4 or 8 turns of the scene (``riemann/policy/turns.py``), on T and NP,
without retraining. ``python sweeps/turns.py [--quick]``.
"""

from riemann.experiments.sweep import main, shipped_sweep

TURNS = [1, 2, 4, 8]


def sweep(name: str, grid: list[int], settings: tuple[str, ...], episodes: int):
    return shipped_sweep(
        name,
        "plane_on_shelf",
        {"turns": grid},
        settings,
        episodes,
        __doc__.split("\n\n")[0],
        turns=lambda p: p["turns"],
    )


def full(args):
    return sweep("turns", TURNS, ("T", "NP"), args.episodes)


def quick(args):
    # Nothing to train: the quick run is two physics episodes of T per cell, 1 and 2 turns.
    return sweep("turns_quick", TURNS[:2], ("T",), 2)


if __name__ == "__main__":
    main("turns", __doc__.split("\n\n")[0], full, quick)
