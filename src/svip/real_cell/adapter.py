"""The real cell's driver adapter, without ROS: the two puppet arms' driver states in, the cell's
14-number joint state out; the graph's commands (a policy's actions, a trajectory per arm)
checked against the cell's limits exactly as the simulated cell checks them
(svip.control.limits, through svip.control.commands), and streamed to the drivers one control
step at a time.

Clocks. The graph's time is seconds since the adapter started (`epoch`, the drivers' clock):
the drivers' stamps less the epoch, so that everything the graph compares (joint states,
frames, get_cell_status) is on one clock, as the simulated cell's is. The commands advance one
control period per tick, whenever the tick comes: a late tick slows a trajectory down, it never
makes a joint jump beyond its velocity limit.

The arms hold where the drivers first report them: until both arms have been heard, no command
is taken (ValueError) and nothing is sent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from svip.action_layout import ACTION_SIZE, ARM_BLOCK, ARMS
from svip.control.commands import ArmCommands
from svip.control.limits import CommandLimits, CommandRejected
from svip.control.trajectory import JointTrajectory
from svip.real_cell.interbotix import ArmState


@dataclass(frozen=True)
class AdapterStatus:
    time: float  # graph time now (s since the epoch)
    control_steps: int  # commands sent since the start
    busy_arms: list[str]


class DriverAdapter:
    def __init__(
        self,
        limits: CommandLimits,
        epoch: float,
        settle_s: float = 1.0,
        settle_tolerance: float = 0.005,
    ) -> None:
        self.limits = limits
        self.epoch = float(epoch)
        self.settle_s = settle_s
        self.settle_tolerance = settle_tolerance
        self.states: dict[str, tuple[float, ArmState]] = {}  # arm -> (graph time, state)
        self.commands: ArmCommands | None = None
        self.applied: np.ndarray | None = None  # the command sent last (14)
        self.steps = 0

    # -- the drivers' side --------------------------------------------------------------------
    def graph_time(self, stamp: float) -> float:
        """A driver's stamp (s) on the graph's clock; ValueError for one before the epoch
        (from before the adapter started, or a driver on another clock)."""
        t = float(stamp) - self.epoch
        if not np.isfinite(t) or t < 0:
            raise ValueError(
                f"stamp {stamp:.3f} s is before the adapter's start ({self.epoch:.3f})"
            )
        return t

    def on_arm_state(self, arm: str, stamp: float, state: ArmState) -> None:
        """One arm's measured state, stamped by its driver."""
        if arm not in ARMS:
            raise ValueError(f"arm must be one of {ARMS}, got {arm!r}")
        self.states[arm] = (self.graph_time(stamp), state)
        if self.commands is None and set(self.states) == set(ARMS):
            start = self.measured()
            self.applied = start.copy()
            self.commands = ArmCommands(self.limits, start, self.settle_s, self.settle_tolerance)

    @property
    def ready(self) -> bool:
        return self.commands is not None

    def measured(self) -> np.ndarray:
        """The 14 measured positions (the latest of each arm)."""
        return self._joined("position")

    def joint_state(self) -> tuple[float, np.ndarray, np.ndarray] | None:
        """(graph time, 14 positions, 14 velocities): the latest of both arms, stamped with the
        older arm's stamp; None before both were heard."""
        if set(self.states) != set(ARMS):
            return None
        t = min(t for t, _ in self.states.values())
        return t, self._joined("position"), self._joined("velocity")

    def _joined(self, part: str) -> np.ndarray:
        out = np.empty(ACTION_SIZE)
        for arm in ARMS:
            out[ARM_BLOCK[arm]] = getattr(self.states[arm][1], part)
        return out

    # -- the graph's commands -------------------------------------------------------------------
    def _queue(self) -> ArmCommands:
        if self.commands is None:
            missing = [a for a in ARMS if a not in self.states]
            raise ValueError(f"no joint states from the {' and '.join(missing)} arm driver yet")
        return self.commands

    @property
    def command_time(self) -> float:
        """The commands' clock: one control period per step sent."""
        return self.steps * self.limits.dt

    def submit_action(self, action: np.ndarray) -> None:
        """A policy's 14-number action for the next step (CommandRejected beyond the limits)."""
        self._queue().submit_action(action, self.applied)

    def submit_trajectory(self, arm: str, trajectory: JointTrajectory) -> None:
        """A trajectory for `arm` from the next step on (ValueError when it breaks a limit)."""
        self._queue().submit_trajectory(arm, trajectory, self.command_time, self.applied)

    def tick(self) -> np.ndarray | None:
        """The next control step's command, checked (None before both arms were heard). A
        target the limits refuse (it cannot come from a checked command; a check is never
        skipped) raises CommandRejected and the arms hold the command sent last."""
        if self.commands is None:
            return None
        target = self.commands.target(self.command_time + self.limits.dt)
        try:
            command = self.limits.checked_command(target, self.applied)
        except CommandRejected:
            self.commands.reset(self.applied)
            raise
        self.applied = command
        self.steps += 1
        return command.copy()

    def status(self, now: float) -> AdapterStatus:
        """The cell's time at driver-clock time `now`, the steps sent and the busy arms."""
        busy = (
            []
            if self.commands is None
            else self.commands.busy(self.command_time, self.measured(), self.applied)
        )
        return AdapterStatus(max(0.0, float(now) - self.epoch), self.steps, busy)


__all__ = ["AdapterStatus", "DriverAdapter"]
