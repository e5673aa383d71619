"""The scripted handoff (ACT's Transfer Cube) in end-effector space, run through IK with the
insertion script's machinery (svip.demos.scripted).

The giver (right arm) grasps the cube from above, high on it, so that part of it sticks out
below its fingertips; lifts it and carries it over the meet point, still pointing down, then
turns its gripper level toward the taker, so that the free part of the cube faces the taker.
The turn is a pitch in the arm's vertical plane (the meet point lies on the line between the
arms' bases): its wrist straightens on the way, and a turn out of that plane through the
straight wrist would spin the forearm faster than its velocity limit. The taker (left
arm), waiting at the start pose until then, comes level from its side, fingers closing
vertically (across the giver's closing axis, so that the four fingers never meet), and closes
on the free part. The giver opens and backs off. Open loop, from the placement alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from svip.action_layout import ACTION_SIZE, ARM_JOINTS, GRIPPER
from svip.cell.cell_config import ARMS, cell_config
from svip.cell.kinematics import Pose, top_down_rotation
from svip.cell.setups import ObjectPose, Setup, arm_base_xy
from svip.config import load_yaml, require
from svip.demos.scripted import Waypoint, first_feasible, phase_steps

GIVE_PHASES = (
    "approach",
    "descend",
    "close",
    "lift",
    "carry",
    "turn",
    "hold",
    "release",
    "withdraw",
)
TAKE_PHASES = ("depart", "approach", "reach", "close")
UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class HandoffConfig:
    """The handoff script's settings (config/demos_handoff.yaml); a `Script`."""

    episode_steps: int
    object: str
    meet: np.ndarray
    giver: str
    taker: str
    grasp_height: float
    natural_yaw: float
    take_offset: float
    reach_gap: float
    approach_height: float
    lift_height: float
    withdraw_gap: float
    gripper_open: float
    gripper_closed: float
    give_phases: dict[str, int]
    take_phases: dict[str, int]

    @classmethod
    def load(cls, name: str = "demos_handoff.yaml") -> HandoffConfig:
        raw = load_yaml(name)
        w = name
        steps = int(require(raw, "episode_steps", w))
        give, take = require(raw, "give", w), require(raw, "take", w)
        phases = require(raw, "phases", w)
        gripper = require(raw, "gripper", w)
        out = cls(
            episode_steps=steps,
            object=str(require(raw, "object", w)),
            meet=np.asarray(require(raw, "meet", w), dtype=float),
            giver=_arm(give, f"{w} give"),
            taker=_arm(take, f"{w} take"),
            grasp_height=float(require(give, "grasp_height", f"{w} give")),
            natural_yaw=float(require(give, "natural_yaw", f"{w} give")),
            take_offset=float(require(take, "grasp_offset", f"{w} take")),
            reach_gap=float(require(take, "reach_gap", f"{w} take")),
            approach_height=float(require(raw, "approach_height", w)),
            lift_height=float(require(raw, "lift_height", w)),
            withdraw_gap=float(require(raw, "withdraw_gap", w)),
            gripper_open=float(require(gripper, "open", f"{w} gripper")),
            gripper_closed=float(require(gripper, "closed", f"{w} gripper")),
            give_phases=phase_steps(
                require(phases, "give", w), GIVE_PHASES, steps, f"{w} phases.give"
            ),
            take_phases=phase_steps(
                require(phases, "take", w), TAKE_PHASES, steps, f"{w} phases.take"
            ),
        )
        if out.giver == out.taker:
            raise ValueError(f"{w}: the giver and the taker must be different arms")
        # the giver opens only once the taker has closed
        if out.take_phases["close"] > out.give_phases["hold"]:
            raise ValueError(f"{w}: phases.take.close must end by phases.give.hold")
        return out

    def actions(self, setup: Setup, start_command: np.ndarray) -> np.ndarray:
        return handoff_actions(setup, start_command, self)


def _arm(raw: dict[str, Any], where: str) -> str:
    arm = str(require(raw, "arm", where))
    if arm not in ARMS:
        raise ValueError(f"{where}: arm must be one of {ARMS}, got {arm!r}")
    return arm


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def cube_grasp_yaws(cube_yaw: float, natural_yaw: float) -> list[float]:
    """The four gripper yaws across a square footprint, nearest the arm's natural first."""
    options = [cube_yaw + k * math.pi / 2 for k in range(4)]
    return sorted(options, key=lambda y: abs(_wrap(y - natural_yaw)))


def _frame(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The rotation with gripper axes x and y (world vectors) as its first columns."""
    return np.column_stack([x, y, np.cross(x, y)])


def toward_taker(cfg: HandoffConfig) -> np.ndarray:
    """The horizontal unit vector from the giver's base to the taker's."""
    d = arm_base_xy(cfg.taker) - arm_base_xy(cfg.giver)
    return np.array([*(d / np.linalg.norm(d)), 0.0])


def giver_waypoints(cube: ObjectPose, rest_z: float, cfg: HandoffConfig, yaw: float):
    """The giver's waypoints for the cube at `cube`, grasped from above at gripper `yaw`."""
    grip = top_down_rotation(yaw)
    centre = np.array([cube.x, cube.y, rest_z])
    grasp_at = np.array([cube.x, cube.y, cfg.grasp_height])
    in_hand = grip.T @ (centre - grasp_at)  # the cube's centre in the gripper frame
    # Level at the meet, pointing at the taker; the closing axis stays horizontal, on the side
    # of the grasp's (the smaller wrist turn). Before the turn, the same gripper centre pointing
    # down, fingers closing along that axis.
    x = toward_taker(cfg)
    across = np.cross(UP, x)
    y = across if grip[:, 1] @ across >= 0 else -across
    level = _frame(x, y)
    at_meet = Pose(cfg.meet - level @ in_hand, level)
    over_meet = Pose(at_meet.position, _frame(-UP, y))
    backed_off = Pose(at_meet.position - cfg.withdraw_gap * x, level)
    p, op, cl = cfg.give_phases, cfg.gripper_open, cfg.gripper_closed
    return [
        Waypoint(p["approach"], Pose(grasp_at + cfg.approach_height * UP, grip), op),
        Waypoint(p["descend"], Pose(grasp_at, grip), op),
        Waypoint(p["close"], Pose(grasp_at, grip), cl),
        Waypoint(p["lift"], Pose(grasp_at + cfg.lift_height * UP, grip), cl),
        Waypoint(p["carry"], over_meet, cl),
        Waypoint(p["turn"], at_meet, cl),
        Waypoint(p["hold"], at_meet, cl),
        Waypoint(p["release"], at_meet, op),
        Waypoint(p["withdraw"], backed_off, op),
    ]


def taker_waypoints(cfg: HandoffConfig, closing_up: float) -> list[Waypoint]:
    """The taker's waypoints: level, pointing at the giver, fingers closing vertically
    (`closing_up` +1 or -1: which way its y axis points)."""
    x = -toward_taker(cfg)
    rotation = _frame(x, closing_up * UP)
    grasp_at = cfg.meet - cfg.take_offset * x
    p, op, cl = cfg.take_phases, cfg.gripper_open, cfg.gripper_closed
    return [
        Waypoint(p["approach"], Pose(grasp_at - cfg.reach_gap * x, rotation), op),
        Waypoint(p["reach"], Pose(grasp_at, rotation), op),
        Waypoint(p["close"], Pose(grasp_at, rotation), cl),
    ]


def handoff_actions(
    setup: Setup, start_command: np.ndarray, cfg: HandoffConfig | None = None
) -> np.ndarray:
    """The (episode_steps, 14) action sequence of the scripted handoff for `setup`."""
    cfg = cfg or HandoffConfig.load()
    cube = setup.pose(cfg.object)
    rest_z = cell_config().objects[cfg.object].rest_z
    steps = cfg.episode_steps
    give = (
        giver_waypoints(cube, rest_z, cfg, y) for y in cube_grasp_yaws(cube.yaw, cfg.natural_yaw)
    )
    take = (taker_waypoints(cfg, up) for up in (1.0, -1.0))
    actions = np.empty((steps, ACTION_SIZE))
    plans = {
        cfg.giver: first_feasible(cfg.giver, give, start_command, steps),
        cfg.taker: first_feasible(
            cfg.taker, take, start_command, steps, depart=cfg.take_phases["depart"]
        ),
    }
    for arm, (q, grip) in plans.items():
        actions[:, ARM_JOINTS[arm]] = q
        actions[:, GRIPPER[arm]] = grip
    return actions
