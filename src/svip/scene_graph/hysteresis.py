"""A two-threshold latch with a dwell time, so that noise around a threshold makes no events."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Latch:
    """A boolean that changes only after `dwell` consecutive frames asking for the change.

    Each frame gives a raw reading: True (the on condition holds, e.g. below the on threshold),
    False (the off condition holds, beyond the off threshold) or None (between the two thresholds,
    or not observed). Only readings that disagree with the state count towards a change; any other
    reading resets the count.
    """

    dwell: int
    state: bool = False
    _count: int = 0

    def __post_init__(self) -> None:
        if self.dwell < 1:
            raise ValueError(f"dwell must be >= 1 frame, got {self.dwell}")

    def update(self, raw: bool | None) -> bool:
        if raw is None or raw == self.state:
            self._count = 0
            return self.state
        self._count += 1
        if self._count >= self.dwell:
            self.state = raw
            self._count = 0
        return self.state


def band(value: float | None, on: float, off: float) -> bool | None:
    """Raw reading of a 'below on' condition with hysteresis band [on, off]: True below `on`,
    False above `off`, None in between or when the value is unknown."""
    if value is None:
        return None
    if value < on:
        return True
    if value > off:
        return False
    return None
