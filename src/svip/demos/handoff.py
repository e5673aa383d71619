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
import zlib
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from svip.action_layout import ACTION_SIZE, ARM_JOINTS, GRIPPER
from svip.cell.cell_config import cell_config
from svip.cell.kinematics import Pose, top_down_rotation
from svip.cell.setups import ObjectPose, Setup, arm_base_xy
from svip.config import require
from svip.demos.scripted import (
    GripperCommands,
    Waypoint,
    arm_setting,
    first_feasible,
    phase_steps,
    script_settings,
    settings_of,
)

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
_S = TypeVar("_S")


@dataclass(frozen=True)
class GiveSpec:
    """The giver: its arm, its top grasp (gripper-centre height, natural yaw), how high it
    approaches and lifts, how far it backs off after letting go."""

    arm: str
    grasp_height: float
    natural_yaw: float
    approach_height: float
    lift_height: float
    withdraw_gap: float


@dataclass(frozen=True)
class TakeSpec:
    """The taker: its arm, where its gripper centre stops short of the cube's centre, and how
    much further back it first stops."""

    arm: str
    grasp_offset: float
    reach_gap: float


@dataclass(frozen=True)
class HandoffConfig:
    """The handoff script's settings (config/demos_handoff.yaml); a `Script`."""

    episode_steps: int
    object: str
    meet: np.ndarray
    meet_spread: np.ndarray  # half-widths (x, y, z) of the per-episode meet point's box
    give: GiveSpec
    take: TakeSpec
    gripper: GripperCommands
    give_phases: dict[str, int]
    take_phases: dict[str, int]

    @classmethod
    def load(cls, name: str = "demos_handoff.yaml") -> HandoffConfig:
        raw, steps = script_settings(name)
        phases = require(raw, "phases", name)
        out = cls(
            episode_steps=steps,
            object=str(require(raw, "object", name)),
            meet=np.asarray(require(raw, "meet", name), dtype=float),
            meet_spread=np.asarray(raw.get("meet_spread", [0.0, 0.0, 0.0]), dtype=float),
            give=_arm_settings(GiveSpec, raw, "give", name),
            take=_arm_settings(TakeSpec, raw, "take", name),
            gripper=GripperCommands.from_mapping(require(raw, "gripper", name), f"{name} gripper"),
            give_phases=phase_steps(
                require(phases, "give", name), GIVE_PHASES, steps, f"{name} phases.give"
            ),
            take_phases=phase_steps(
                require(phases, "take", name), TAKE_PHASES, steps, f"{name} phases.take"
            ),
        )
        if out.meet.shape != (3,) or out.meet_spread.shape != (3,) or np.any(out.meet_spread < 0):
            raise ValueError(f"{name}: meet and meet_spread must be 3 numbers, the spread >= 0")
        if out.give.arm == out.take.arm:
            raise ValueError(f"{name}: the giver and the taker must be different arms")
        # the giver opens only once the taker has closed
        if out.take_phases["close"] > out.give_phases["hold"]:
            raise ValueError(f"{name}: phases.take.close must end by phases.give.hold")
        return out

    def actions(self, setup: Setup, start_command: np.ndarray) -> np.ndarray:
        return handoff_actions(setup, start_command, self)

    def meet_point(self, setup: Setup) -> np.ndarray:
        """This episode's meet point: `meet` moved uniformly within `meet_spread`, drawn from
        the setup's seed and stream (the same placement gives the same episode). The rule and
        its reason: with one meet point every demonstration passes through the same states at
        the handover, and a policy that never saw a state a little off them releases the cube
        at random when execution drifts there."""
        if not np.any(self.meet_spread):
            return self.meet.copy()
        salt = zlib.crc32(f"handoff-meet/{setup.stream}/{setup.name}".encode())
        rng = np.random.default_rng([salt, int(setup.seed)])
        return self.meet + rng.uniform(-1.0, 1.0, 3) * self.meet_spread


def _arm_settings(cls: type[_S], raw: dict[str, Any], key: str, name: str) -> _S:
    """The giver's or the taker's settings: its `arm` and its numbers."""
    where = f"{name} {key}"
    section = require(raw, key, name)
    return settings_of(cls, section, where, arm=arm_setting(section, where))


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
    d = arm_base_xy(cfg.take.arm) - arm_base_xy(cfg.give.arm)
    return np.array([*(d / np.linalg.norm(d)), 0.0])


def giver_waypoints(
    cube: ObjectPose, rest_z: float, cfg: HandoffConfig, yaw: float, meet: np.ndarray
):
    """The giver's waypoints for the cube at `cube`, grasped from above at gripper `yaw`, handed
    over with its centre at `meet`."""
    grip = top_down_rotation(yaw)
    centre = np.array([cube.x, cube.y, rest_z])
    grasp_at = np.array([cube.x, cube.y, cfg.give.grasp_height])
    in_hand = grip.T @ (centre - grasp_at)  # the cube's centre in the gripper frame
    # Level at the meet, pointing at the taker; the closing axis stays horizontal, on the side
    # of the grasp's (the smaller wrist turn). Before the turn, the same gripper centre pointing
    # down, fingers closing along that axis.
    x = toward_taker(cfg)
    across = np.cross(UP, x)
    y = across if grip[:, 1] @ across >= 0 else -across
    level = _frame(x, y)
    at_meet = Pose(meet - level @ in_hand, level)
    over_meet = Pose(at_meet.position, _frame(-UP, y))
    backed_off = Pose(at_meet.position - cfg.give.withdraw_gap * x, level)
    p, op, cl = cfg.give_phases, cfg.gripper.open, cfg.gripper.closed
    return [
        Waypoint(p["approach"], Pose(grasp_at + cfg.give.approach_height * UP, grip), op),
        Waypoint(p["descend"], Pose(grasp_at, grip), op),
        Waypoint(p["close"], Pose(grasp_at, grip), cl),
        Waypoint(p["lift"], Pose(grasp_at + cfg.give.lift_height * UP, grip), cl),
        Waypoint(p["carry"], over_meet, cl),
        Waypoint(p["turn"], at_meet, cl),
        Waypoint(p["hold"], at_meet, cl),
        Waypoint(p["release"], at_meet, op),
        Waypoint(p["withdraw"], backed_off, op),
    ]


def taker_waypoints(cfg: HandoffConfig, closing_up: float, meet: np.ndarray) -> list[Waypoint]:
    """The taker's waypoints to the cube at `meet`: level, pointing at the giver, fingers
    closing vertically (`closing_up` +1 or -1: which way its y axis points)."""
    x = -toward_taker(cfg)
    rotation = _frame(x, closing_up * UP)
    grasp_at = meet - cfg.take.grasp_offset * x
    p, op, cl = cfg.take_phases, cfg.gripper.open, cfg.gripper.closed
    return [
        Waypoint(p["approach"], Pose(grasp_at - cfg.take.reach_gap * x, rotation), op),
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
    meet = cfg.meet_point(setup)
    give = (
        giver_waypoints(cube, rest_z, cfg, y, meet)
        for y in cube_grasp_yaws(cube.yaw, cfg.give.natural_yaw)
    )
    take = (taker_waypoints(cfg, up, meet) for up in (1.0, -1.0))
    actions = np.empty((steps, ACTION_SIZE))
    plans = {
        cfg.give.arm: first_feasible(cfg.give.arm, give, start_command, steps),
        cfg.take.arm: first_feasible(
            cfg.take.arm, take, start_command, steps, depart=cfg.take_phases["depart"]
        ),
    }
    for arm, (q, grip) in plans.items():
        actions[:, ARM_JOINTS[arm]] = q
        actions[:, GRIPPER[arm]] = grip
    return actions
