"""The arms' commands as a cell runs them, simulated or real: each command checked against the
limits (svip.control.limits) when it arrives, queued in the multiplexer (svip.control.mux), and
an arm counted busy while its trajectory runs and then settles.

An arm is busy from a trajectory's acceptance until it has ended and the arm has settled onto
its last point: within `settle_tolerance` rad of the applied command, or `settle_s` after it
ended, whichever comes first (an arm held back by a contact still frees up).
"""

from __future__ import annotations

import numpy as np

from svip.action_layout import ARM_JOINTS
from svip.control.limits import CommandLimits
from svip.control.mux import CommandMux
from svip.control.trajectory import JointTrajectory


class ArmCommands:
    def __init__(
        self,
        limits: CommandLimits,
        command: np.ndarray,
        settle_s: float = 1.0,
        settle_tolerance: float = 0.005,
    ) -> None:
        """`command`: the 14 numbers the arms hold now (the start of every check)."""
        self.limits = limits
        self.settle_s = settle_s
        self.settle_tolerance = settle_tolerance
        self.reset(command)

    def reset(self, command: np.ndarray) -> None:
        """Forget every queued command; the arms hold `command`."""
        self.mux = CommandMux(command)
        self._settling: dict[str, float] = {}

    def submit_action(self, action: np.ndarray, applied: np.ndarray) -> None:
        """Queue a 14-number action for the next step, checked against the limits from the
        applied command `applied` (CommandRejected, a ValueError, beyond them)."""
        self.mux.set_action(self.limits.checked_command(action, applied))

    def submit_trajectory(
        self, arm: str, trajectory: JointTrajectory, now: float, applied: np.ndarray
    ) -> None:
        """Queue a trajectory for `arm` starting at time `now`, checked as a whole from the
        applied command `applied` (14 numbers; ValueError when it breaks a limit)."""
        previous = np.asarray(applied, dtype=np.float64)[ARM_JOINTS.get(arm, slice(0, 0))]
        trajectory = self.limits.checked_trajectory(arm, trajectory, previous)
        self.mux.set_trajectory(arm, trajectory, now)
        self._settling[arm] = now + trajectory.duration + self.settle_s

    def target(self, t: float) -> np.ndarray:
        """The 14-number target for time t (finished trajectories leave their last point)."""
        return self.mux.target(t)

    def busy(self, t: float, measured: np.ndarray, applied: np.ndarray) -> list[str]:
        """Arms with a trajectory still running at time t, or still settling onto its last
        point (the `measured` joints against the `applied` command, 14 numbers each)."""
        running = self.mux.busy(t)
        for arm in running:
            self._settling[arm] = t + self.settle_s
        for arm, until in list(self._settling.items()):
            if arm in running:
                continue
            part = ARM_JOINTS[arm]
            error = np.abs(np.asarray(measured)[part] - np.asarray(applied)[part])
            if t >= until or error.max() < self.settle_tolerance:
                del self._settling[arm]
        return sorted(set(running) | set(self._settling))


__all__ = ["ArmCommands"]
