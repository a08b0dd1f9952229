"""How a trained stage makes its predictions: the turns of the scene it averages, whether
registration refines its pose, whether a place is moved by how the object sits in the hand.

A checkpoint records them (:data:`CHECKPOINT_KEY`) with the table row they were measured
by (``riemann.reproduce`` writes them when it ships a stage), so that ``predict(xyz, rgb)``,
``riemann.predict``, ``riemann.serve`` and ``riemann.evaluate`` without options do what the
tables did; their options override one setting at a time.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

CHECKPOINT_KEY = "prediction"


@dataclass(frozen=True)
class PredictionSettings:
    """A stage's prediction settings; the defaults are those of a checkpoint that records
    none (one reading of the scene, refined where the checkpoint has a template)."""

    turns: int = 1  # of the scene, averaged (riemann.policy.turns)
    refine: bool = True  # by the registration template, where the checkpoint has one
    in_hand: bool = True  # a refined place moved by how the object sits in the hand
    # phi's strongest modes read as hypotheses for registration to choose between
    # (RiEMannPolicy.read_modes); 1: the strongest alone. An alternative to turns.
    modes: int = 1

    def __post_init__(self) -> None:
        for name in ("turns", "modes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be at least 1 (an integer), got {value!r}")
        if self.turns > 1 and self.modes > 1:
            raise ValueError(
                f"turns ({self.turns}) and modes ({self.modes}) are alternatives: one of them is 1"
            )
        for name in ("refine", "in_hand"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")

    def override(self, **given: Any) -> PredictionSettings:
        """These settings with those given (not None) in their place; a count given alone
        of turns and modes sets the other to 1, so that it overrides the checkpoint's."""
        given = {k: v for k, v in given.items() if v is not None}
        for name, other in (("turns", "modes"), ("modes", "turns")):
            if given.get(name, 1) > 1 and other not in given:
                given[other] = 1
        return replace(self, **given)

    def state(self) -> dict[str, Any]:
        """The checkpoint entry (:data:`CHECKPOINT_KEY`)."""
        return asdict(self)

    @classmethod
    def from_state(cls, state: Any, source: str) -> PredictionSettings:
        """The settings of a checkpoint's entry; errors name ``source`` and the field."""
        if not isinstance(state, dict):
            raise ValueError(f"{source}: {CHECKPOINT_KEY} must be a mapping, got {state!r}")
        unknown = set(state) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"{source}: {CHECKPOINT_KEY} has unknown fields {sorted(unknown)}")
        try:
            return cls(**state)
        except ValueError as e:
            raise ValueError(f"{source}: {CHECKPOINT_KEY}: {e}") from e
