"""Registration refinement by stage: the shipped mug_on_rack policy with no stage, the
pick alone or the pick and the place refined by registration onto their demos
(``riemann/policy/registration.py``), on T, NI and NP, without retraining.
``python sweeps/registration.py [--quick]``.
"""

from riemann.experiments.sweep import main, shipped_sweep

REFINED = ["none", "pick", "pick+place"]


def stages(cell: str) -> tuple[str, ...]:
    return () if cell == "none" else tuple(cell.split("+"))


def sweep(name: str, grid: list[str], settings: tuple[str, ...], episodes: int):
    return shipped_sweep(
        name,
        "mug_on_rack",
        {"refined": grid},
        settings,
        episodes,
        __doc__.split("\n\n")[0],
        refine=lambda p: stages(p["refined"]),
    )


def full(args):
    return sweep("registration", REFINED, ("T", "NI", "NP"), args.episodes)


def quick(args):
    # Nothing to train: two physics episodes of T per cell, nothing and the pick refined.
    return sweep("registration_quick", REFINED[:2], ("T",), 2)


if __name__ == "__main__":
    main("registration", __doc__.split("\n\n")[0], full, quick)
