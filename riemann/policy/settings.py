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

    def __post_init__(self) -> None:
        if isinstance(self.turns, bool) or not isinstance(self.turns, int) or self.turns < 1:
            raise ValueError(f"turns must be at least 1 (an integer), got {self.turns!r}")
        for name in ("refine", "in_hand"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")

    def override(
        self, turns: int | None = None, refine: bool | None = None, in_hand: bool | None = None
    ) -> PredictionSettings:
        """These settings with those given (not None) in their place."""
        given = {"turns": turns, "refine": refine, "in_hand": in_hand}
        return replace(self, **{k: v for k, v in given.items() if v is not None})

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
