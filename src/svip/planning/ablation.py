"""Ablations of the planner's learned parts, for `svip eval --ablate NAME`: what each part is
worth is measured by running the same trials without it.

- validator: SafeBiOp always holds (every predicted closest distance is infinite), so the
  planner never moves an object out of a skill's way; the rest of the models as they are.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

ABLATIONS = ("validator",)


class WithoutValidator:
    """SkillModels whose feasibility validator says every skill start is safe."""

    def __init__(self, models: Any) -> None:
        self.models = models

    def biop_distance(
        self, skill: str, q_start: np.ndarray, position: np.ndarray, feature: np.ndarray
    ) -> np.ndarray:
        q = np.atleast_2d(np.asarray(q_start, dtype=np.float64))
        return np.full(len(q), np.inf)

    def __getattr__(self, name: str) -> Any:  # everything else from the models it wraps
        return getattr(self.models, name)


def parse_ablations(names: Sequence[str]) -> tuple[str, ...]:
    """The ablations named (each once, in ABLATIONS' order); an unknown name is an error."""
    unknown = sorted(set(names) - set(ABLATIONS))
    if unknown:
        raise ValueError(f"--ablate: unknown {unknown}; choose from {', '.join(ABLATIONS)}")
    return tuple(a for a in ABLATIONS if a in names)


def ablate(models: Any, names: Sequence[str]) -> Any:
    """The models with the named parts taken out."""
    for name in parse_ablations(names):
        if name == "validator":
            models = WithoutValidator(models)
    return models
