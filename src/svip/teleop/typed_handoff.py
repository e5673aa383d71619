"""The key presses an operator could type to hand the cube over (tasks.yaml `handoff`), for a
placement: the operator aims at the poses the scripted handoff passes through (svip.demos.
handoff: the giver's top grasp, lift, carry over the meet point and turn toward the taker; the
taker's level approach and reach; the release and the giver backing off), one arm at a time,
in the key map's steps.

Toward each pose the operator first turns the gripper (pitch, roll, yaw about the world axes,
coarse presses then fine ones), then moves it, the three axes' presses mixed evenly (as one
pressing the keys in turn keeps near the straight line: a gripper pointing down cannot reach
far out at the start pose's height, so moving across first and down after fails). What is left
below half a fine step is not pressed. The placement is read as the
scripted demonstrations read it (the operator sees where the cube is); the episode is
recorded from the presses alone.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

from svip.action_layout import ARM_JOINTS, ARMS, GRIPPER
from svip.cell.cell_config import cell_config
from svip.cell.kinematics import Pose, arm_kinematics
from svip.cell.setups import Setup
from svip.demos.handoff import (
    GIVE_PHASES,
    HandoffConfig,
    cube_grasp_yaws,
    giver_waypoints,
    taker_waypoints,
)
from svip.demos.scripted import Waypoint
from svip.teleop.keys import AXES, KeyAction, KeyMap
from svip.teleop.operator import moved
from svip.teleop.settings import TeleopSettings

# Turns in this order about the world axes (extrinsic): pitch, roll, yaw. Pitch first levels
# the taker's gripper before its quarter-turn roll, which then needs no yaw: in roll, pitch, yaw
# order the taker's first yaw press came near its wrist's singular posture and was refused
# (IK swung the forearm 0.85 rad).
TURN_ORDER = "yxz"
# the trailing stillness: the taker holds the cube while the referee's 0.5 s hold runs out
FINAL_WAITS = 10


class _Typist:
    """Presses typed so far and the targets they leave (the operator's own arithmetic)."""

    def __init__(self, settings: TeleopSettings, start: dict[str, Pose]) -> None:
        self.settings, self.keys = settings, settings.keys
        self.targets = dict(start)
        self.presses: list[str] = []
        self.arm = ""
        self.gripper: dict[str, float] = {}

    def press(self, key: str) -> None:
        action = self.keys[key]
        if action.kind in ("move", "turn"):
            self.targets[self.arm] = moved(self.targets[self.arm], action, self.settings)
        self.presses.append(key)

    def select(self, arm: str) -> None:
        if arm != self.arm:
            self.press(self.keys.key_for("arm", value=arm))
            self.arm = arm

    def set_gripper(self, value: float) -> None:
        if self.gripper.get(self.arm) != value:
            self.press(self.keys.key_for("gripper", value="open" if value >= 0.5 else "close"))
            self.gripper[self.arm] = value

    def _steps(self, kind: str, axis: str, amount: float) -> list[str]:
        """Presses for `amount` along / about one axis: coarse ones, then fine ones."""
        s = self.settings
        if kind == "move":
            coarse, fine = s.step_m, s.fine_step_m
        else:
            coarse, fine = s.step_rad, s.fine_step_rad
        sign = 1.0 if amount >= 0 else -1.0
        n_coarse = int(abs(amount) // coarse)
        n_fine = round((abs(amount) - n_coarse * coarse) / fine)
        key = self.keys.key_for(kind, axis=axis, sign=sign)
        return [key] * n_coarse + [key.upper()] * n_fine

    def turn_to(self, rotation: np.ndarray) -> None:
        current = self.targets[self.arm].rotation
        with warnings.catch_warnings():  # a quarter-turn roll is gimbal lock: still exact
            warnings.simplefilter("ignore", UserWarning)
            relative = Rotation.from_matrix(rotation @ current.T).as_euler(TURN_ORDER)
        for axis, angle in zip(TURN_ORDER, _shortest_angles(relative), strict=True):
            for key in self._steps("turn", axis, float(angle)):
                self.press(key)

    def move_to(self, position: np.ndarray) -> None:
        delta = position - self.targets[self.arm].position
        per_axis = [self._steps("move", a, float(delta[i])) for i, a in enumerate(AXES)]
        for key in _spread(per_axis):
            self.press(key)

    def reach(self, waypoint: Waypoint) -> None:
        self.turn_to(waypoint.pose.rotation)
        self.move_to(waypoint.pose.position)
        self.set_gripper(waypoint.gripper)

    def wait(self, n: int) -> None:
        key = next(k for k, a in self.keys.actions.items() if a.kind == "wait")
        for _ in range(n):
            self.press(key)


def _wrap(angle: float) -> float:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _shortest_angles(angles: np.ndarray) -> np.ndarray:
    """Of the two angle triples of one rotation, (a, b, c) and (a + pi, pi - b, c + pi), the
    one of fewer presses (a middle turn past a quarter turn is the second's)."""
    a, b, c = angles
    twin = np.array([_wrap(a + np.pi), _wrap(np.pi - b), _wrap(c + np.pi)])
    return twin if np.abs(twin).sum() < np.abs(angles).sum() else angles


def _spread(runs: list[list[str]]) -> list[str]:
    """The presses of several axes mixed evenly, as one pressing the keys in turn moves near
    the straight line (each run's i-th press at (i + 1/2) / its length of the way)."""
    placed = [
        ((i + 0.5) / len(run), a, key) for a, run in enumerate(runs) for i, key in enumerate(run)
    ]
    return [key for _, _, key in sorted(placed)]


def handoff_presses(
    setup: Setup,
    start_command: np.ndarray,
    settings: TeleopSettings,
    cfg: HandoffConfig | None = None,
) -> list[str]:
    """The presses of one teleoperated handoff of `setup`'s cube, from the cell's start
    command."""
    cfg = cfg or HandoffConfig.load()
    cube = setup.pose(cfg.object)
    rest_z = cell_config().objects[cfg.object].rest_z
    meet = cfg.meet_point(setup)
    yaw = cube_grasp_yaws(cube.yaw, cfg.give.natural_yaw)[0]
    give = dict(zip(GIVE_PHASES, giver_waypoints(cube, rest_z, cfg, yaw, meet), strict=True))
    take = taker_waypoints(cfg, 1.0, meet)
    start = {arm: arm_kinematics(arm).fk(start_command[ARM_JOINTS[arm]]) for arm in ARMS}
    t = _Typist(settings, start)
    t.gripper = {arm: float(start_command[GRIPPER[arm]]) for arm in start}
    t.select(cfg.give.arm)
    for phase in ("approach", "descend", "close", "lift", "carry", "turn"):
        t.reach(give[phase])
    t.select(cfg.take.arm)
    for waypoint in take:
        t.reach(waypoint)
    t.select(cfg.give.arm)
    for phase in ("release", "withdraw"):
        t.reach(give[phase])
    t.wait(FINAL_WAITS)
    return t.presses


def describe(presses: list[str], keys: KeyMap) -> str:
    """Counts of the presses by kind."""
    kinds: dict[str, int] = {}
    for key in presses:
        action: KeyAction = keys[key]
        kinds[action.kind] = kinds.get(action.kind, 0) + 1
    return ", ".join(f"{n} {k}" for k, n in kinds.items())
