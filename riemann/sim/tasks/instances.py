"""Named instances of each task's target object (training, held-out, Table 6)."""

from __future__ import annotations

from riemann.assets import (
    DEFORMED_MUGS,
    NEW_FAUCETS,
    NEW_MUGS,
    NEW_PLANES,
    TRAIN_FAUCETS,
    TRAIN_MUGS,
    TRAIN_PLANES,
)


def instance_names(task: str) -> tuple[list[str], list[str]]:
    """(training, held-out) instance names of a task's target object."""
    sets = {
        "mug_on_rack": (TRAIN_MUGS, NEW_MUGS),
        "plane_on_shelf": (TRAIN_PLANES, NEW_PLANES),
        "turn_faucet": (TRAIN_FAUCETS, NEW_FAUCETS),
    }[task]
    return list(sets[0]), list(sets[1])


def all_instances(task: str) -> dict:
    """Every named instance of a task's target object, the Table 6 mugs included."""
    return {
        "mug_on_rack": {**TRAIN_MUGS, **NEW_MUGS, **DEFORMED_MUGS},
        "plane_on_shelf": {**TRAIN_PLANES, **NEW_PLANES},
        "turn_faucet": {**TRAIN_FAUCETS, **NEW_FAUCETS},
    }[task]
