"""A timed joint-space trajectory, sampled by linear interpolation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointTrajectory:
    """Waypoints `positions[k]` (K, D) to be reached at `times[k]` seconds after the start."""

    times: np.ndarray
    positions: np.ndarray

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=np.float64).reshape(-1)
        positions = np.asarray(self.positions, dtype=np.float64)
        if positions.ndim != 2 or len(positions) != len(times):
            raise ValueError(
                f"trajectory: {len(times)} times but positions of shape {positions.shape}"
            )
        if len(times) == 0:
            raise ValueError("trajectory: no waypoints")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(positions))):
            raise ValueError("trajectory: contains NaN or infinite values")
        if times[0] < 0 or np.any(np.diff(times) <= 0):
            raise ValueError("trajectory: times must start at >= 0 and strictly increase")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def dof(self) -> int:
        return int(self.positions.shape[1])

    def sample(self, t: float) -> np.ndarray:
        """Position at time t (held at the first/last waypoint outside the time range)."""
        return np.array([np.interp(t, self.times, self.positions[:, j]) for j in range(self.dof)])

    @staticmethod
    def from_path(path: np.ndarray, max_velocity: np.ndarray, min_segment_s: float = 0.02):
        """Time a geometric path (K, D) so that no joint exceeds max_velocity (D,) on a segment."""
        path = np.asarray(path, dtype=np.float64)
        limits = np.broadcast_to(np.asarray(max_velocity, dtype=np.float64), path.shape[1:])
        if np.any(limits <= 0):
            raise ValueError("trajectory: velocity limits must be positive")
        steps = np.abs(np.diff(path, axis=0)) / limits
        durations = np.maximum(steps.max(axis=1, initial=0.0), min_segment_s)
        times = np.concatenate([[0.0], np.cumsum(durations)])
        return JointTrajectory(times, path)
