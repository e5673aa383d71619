"""Conversions between simulated time in seconds and ROS time (nanoseconds, builtin Time)."""

from __future__ import annotations

import math

NS_PER_S = 1_000_000_000


def seconds_to_ns(t: float) -> int:
    """Seconds (finite, >= 0) to integer nanoseconds, rounded to the nearest nanosecond."""
    if not math.isfinite(t) or t < 0:
        raise ValueError(f"time must be a finite number of seconds >= 0, got {t!r}")
    return round(t * NS_PER_S)


def ns_to_seconds(ns: int) -> float:
    """Integer nanoseconds to seconds."""
    return ns / NS_PER_S


def ns_to_sec_nanosec(ns: int) -> tuple[int, int]:
    """Nanoseconds to the (sec, nanosec) pair of builtin_interfaces/Time."""
    return ns // NS_PER_S, ns % NS_PER_S


def sec_nanosec_to_ns(sec: int, nanosec: int) -> int:
    """The (sec, nanosec) pair of builtin_interfaces/Time to nanoseconds."""
    return int(sec) * NS_PER_S + int(nanosec)
