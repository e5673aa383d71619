"""The one deadline a planning call runs to, passed down to everything in it that takes time.

A plan is bounded by its limit only if every long call in it is: the symbolic search, each
stream's sample loop and each motion planned are given at most what is left of the one
deadline of the call (never a fixed time of their own), and stop when it has passed. The clock
is part of it so that a test can spend it without waiting."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Deadline:
    """A point in time on `clock` (seconds); `never()` for no limit."""

    at: float
    clock: Callable[[], float] = field(default=time.perf_counter, compare=False)

    @classmethod
    def after(cls, seconds: float, clock: Callable[[], float] = time.perf_counter) -> Deadline:
        return cls(clock() + float(seconds), clock)

    @classmethod
    def never(cls) -> Deadline:
        return cls(float("inf"))

    def left(self) -> float:
        """Seconds until the deadline, 0 once it has passed."""
        return max(0.0, self.at - self.clock())

    def passed(self) -> bool:
        return self.clock() >= self.at

    def cap(self, seconds: float) -> float:
        """`seconds`, or what is left if that is less."""
        return min(float(seconds), self.left())
