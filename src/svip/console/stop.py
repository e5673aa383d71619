"""Stop: hold the arms where they are.

Cancelling a plan stops the executive at its next wait, but a trajectory the bridge has taken
runs on to its end (the bridge keeps the newest command of each arm: a trajectory replaces the
arm's running one). So a stop ends with one trajectory per arm, every arm, from the bridge's
applied command onto the measured joints: the running motion is replaced, and an arm its
command was pulling (a policy's last target, a contact) stops where it is instead of going
on. Within the velocity limits, the grippers keep their commands (a held object stays held).
"""

from __future__ import annotations

import numpy as np

from svip.action_layout import ACTION_SIZE, ARM_JOINTS, ARMS, GRIPPER
from svip.control.trajectory import JointTrajectory
from svip.primitives import timed


def hold_here(
    command: np.ndarray, q: np.ndarray, velocity_limits: np.ndarray, speed: float
) -> list[tuple[str, JointTrajectory]]:
    """(arm, trajectory) for both arms: from `command` (14, the bridge's) onto `q` (14, the
    measured joints), each joint at most `speed` times its velocity limit (6)."""
    command = np.asarray(command, dtype=float).reshape(-1)
    q = np.asarray(q, dtype=float).reshape(-1)
    for name, values in (("command", command), ("joints", q)):
        if values.shape != (ACTION_SIZE,) or not np.all(np.isfinite(values)):
            raise ValueError(f"hold: {name} must be {ACTION_SIZE} finite numbers")
    out = []
    for arm in ARMS:
        joints = ARM_JOINTS[arm]
        path = np.vstack([command[joints], q[joints]])
        out.append((arm, timed(path, command[GRIPPER[arm]], velocity_limits, speed)))
    return out
