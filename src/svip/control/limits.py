"""The cell's command limits, checked before anything moves: the simulated cell (svip.cell)
and the real cell's driver adapter (svip.real_cell) apply the same checks to the same
commands.

A 14-number command (svip.action_layout) must be finite; each arm's six joint targets lie within
their joint ranges and within velocity_limit * dt of the previous command; each gripper within
[0, 1]. With `on_limit="reject"` a command that breaks a limit raises CommandRejected (a
ValueError) and nothing moves; with `on_limit="clip"` it is clipped into the limits. A tolerance
of `tolerance` rad is allowed beyond each limit before a command is rejected.

A trajectory for one arm (6 joints, or 6 joints and its gripper) is checked as a whole before
it is accepted: every waypoint within the joint ranges (at most `trajectory_slack` rad beyond is
clipped onto them: a start taken from measured positions may lie just past a limit), grippers in
[0, 1], at most `max_trajectory_s` long, and its targets sampled at every control step within
the velocity limit of each other and of the arm's command now.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from svip.action_layout import ACTION_SIZE, ARM_BLOCK_SIZE, ARM_DOF, ARM_JOINTS, GRIPPER
from svip.control.mux import check_arm_dof
from svip.control.trajectory import JointTrajectory

LIMIT_MODES = ("reject", "clip")
# The longest trajectory accepted: far longer than any planned motion (a few seconds), short
# enough to check step by step at once (a trajectory of 2^31 s asked for 800 GiB of ticks).
MAX_TRAJECTORY_S = 600.0


class CommandRejected(ValueError):
    """A command broke a joint position or velocity limit; the arms were not moved."""


@dataclass(frozen=True)
class CommandLimits:
    """Joint ranges per arm (`lower`, `upper`: 6 numbers each, rad), the joints' velocity
    limits (6, rad/s) at a control period `dt` (s), and what to do beyond them."""

    joint_names: tuple[str, ...]  # the six arm joints, for messages
    lower: dict[str, np.ndarray]
    upper: dict[str, np.ndarray]
    velocity: np.ndarray
    dt: float
    tolerance: float
    on_limit: str = "reject"
    trajectory_slack: float = 0.02
    max_trajectory_s: float = MAX_TRAJECTORY_S

    def __post_init__(self) -> None:
        if self.on_limit not in LIMIT_MODES:
            raise ValueError(f"on_limit must be one of {LIMIT_MODES}, got {self.on_limit!r}")
        if set(self.lower) != set(ARM_JOINTS) or set(self.upper) != set(ARM_JOINTS):
            raise ValueError(f"joint ranges must be given for the arms {sorted(ARM_JOINTS)}")
        if len(self.joint_names) != ARM_DOF or np.shape(self.velocity) != (ARM_DOF,):
            raise ValueError(f"limits: expected {ARM_DOF} joint names and velocity limits")

    @property
    def step(self) -> np.ndarray:
        """How far each joint may move in one control step (rad)."""
        return self.velocity * self.dt

    # -- one command ----------------------------------------------------------------------------
    def checked_command(self, action: np.ndarray, previous: np.ndarray) -> np.ndarray:
        """The command to apply for `action` after the command `previous` (see the module
        docstring); ValueError for a command of the wrong size or with non-finite values,
        always."""
        try:
            a = np.asarray(action, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action must be {ACTION_SIZE} numbers: {exc}") from exc
        if np.ndim(action) != 1 or a.size != ACTION_SIZE:
            raise ValueError(f"action must be {ACTION_SIZE} numbers, got shape {np.shape(action)}")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ValueError(f"action has non-finite values at indices {bad.tolist()}")
        out = a.copy()
        for arm, part in ARM_JOINTS.items():
            out[part] = self._checked_arm(arm, a[part], np.asarray(previous)[part])
            out[GRIPPER[arm]] = self._checked_gripper(arm, a[GRIPPER[arm]])
        return out

    def _checked_arm(self, arm: str, q: np.ndarray, previous: np.ndarray) -> np.ndarray:
        tol, step = self.tolerance, self.step
        lower, upper = self.lower[arm], self.upper[arm]
        if self.on_limit == "clip":
            q = np.clip(q, lower, upper)
            return np.clip(q, previous - step, previous + step)
        outside = np.flatnonzero((q < lower - tol) | (q > upper + tol))
        if outside.size:
            j = int(outside[0])
            raise CommandRejected(
                f"{arm} {self.joint_names[j]} target {q[j]:.4f} outside "
                f"[{lower[j]:.4f}, {upper[j]:.4f}]"
            )
        too_fast = np.flatnonzero(np.abs(q - previous) > step + tol)
        if too_fast.size:
            j = int(too_fast[0])
            raise CommandRejected(
                f"{arm} {self.joint_names[j]} target moves {abs(q[j] - previous[j]):.4f} rad "
                f"in one step; the velocity limit allows {step[j]:.4f}"
            )
        return q

    def _checked_gripper(self, arm: str, g: float) -> float:
        if self.on_limit == "clip":
            return float(np.clip(g, 0.0, 1.0))
        if not -self.tolerance <= g <= 1.0 + self.tolerance:
            raise CommandRejected(f"{arm} gripper command {g:.4f} outside [0, 1]")
        return float(np.clip(g, 0.0, 1.0))

    # -- one trajectory -------------------------------------------------------------------------
    def checked_trajectory(
        self, arm: str, trajectory: JointTrajectory, previous: np.ndarray
    ) -> JointTrajectory:
        """`trajectory` for `arm` as it may run from the arm's command `previous` (its six
        joints), waypoints just past a joint range clipped onto it; ValueError for one that
        breaks a limit (see the module docstring)."""
        if arm not in ARM_JOINTS:
            raise ValueError(f"arm must be 'left' or 'right', got {arm!r}")
        check_arm_dof(arm, trajectory)
        if trajectory.duration > self.max_trajectory_s:
            raise ValueError(
                f"trajectory for {arm}: lasts {trajectory.duration:.6g} s, longer than "
                f"{self.max_trajectory_s:.0f} s"
            )
        lower, upper = self.lower[arm], self.upper[arm]
        joints = trajectory.positions[:, :ARM_DOF]
        slack = self.trajectory_slack
        beyond = (joints < lower - slack) | (joints > upper + slack)
        outside = np.flatnonzero(np.any(beyond, axis=0))
        if outside.size:
            name = self.joint_names[int(outside[0])]
            raise ValueError(f"trajectory for {arm}: {name} leaves its joint range")
        if np.any((joints < lower) | (joints > upper)):
            positions = trajectory.positions.copy()
            positions[:, :ARM_DOF] = np.clip(joints, lower, upper)
            trajectory = JointTrajectory(trajectory.times, positions)
        if trajectory.dof == ARM_BLOCK_SIZE:
            g = trajectory.positions[:, ARM_DOF]
            if np.any((g < 0) | (g > 1)):
                raise ValueError(f"trajectory for {arm}: gripper values must lie in [0, 1]")
        ticks = np.arange(0.0, trajectory.duration + self.dt, self.dt)
        samples = np.stack(
            [
                np.interp(ticks, trajectory.times, trajectory.positions[:, j])
                for j in range(ARM_DOF)
            ],
            axis=1,
        )  # trajectory.sample at every tick
        steps = np.abs(np.diff(np.vstack([np.asarray(previous)[:ARM_DOF], samples]), axis=0))
        allowed = self.step + self.tolerance
        if np.any(steps > allowed):
            k, j = np.argwhere(steps > allowed)[0]
            raise ValueError(
                f"trajectory for {arm}: {self.joint_names[j]} would move "
                f"{steps[k, j]:.4f} rad in one step at t={ticks[k]:.2f} s "
                f"(limit {allowed[j]:.4f}); slow it down"
            )
        return trajectory


__all__ = ["LIMIT_MODES", "MAX_TRAJECTORY_S", "CommandLimits", "CommandRejected"]
