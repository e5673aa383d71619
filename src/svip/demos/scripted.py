"""The scripted bimanual insertion in end-effector space (ACT-like), run through IK, and the
machinery every task's script shares (waypoints, their interpolation, IK into checked joint
targets, running an episode).

For each arm: from the start pose to above its object (joint-space interpolation: the start
pose is near a wrist singularity), down, close, lift, carry to the meet point, insert. Between
waypoints the gripper-centre pose is interpolated in time (linear position, slerp rotation) and
turned into joint targets by IK warm-started at the previous step's solution. The script is
open loop: the whole action sequence follows from the setup's object poses, as ACT's scripted
policy reads them from the initial state.

A task's script is a `Script`: settings that know their episode length and turn a placement
into the episode's actions (`DemoConfig` here, the handoff's in svip.demos.handoff; the task
names its script in config/tasks.yaml, svip.demos.scripts finds it).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, fields
from typing import Any, Protocol, TypeVar

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from svip.action_layout import ACTION_SIZE, ARM_JOINTS, GRIPPER
from svip.cell.cell_config import ARMS, cell_config
from svip.cell.env import Cell
from svip.cell.kinematics import Pose, arm_kinematics, top_down_rotation
from svip.cell.setups import ObjectPose, Setup, sample_setup
from svip.config import config_loader, load_yaml, require

PHASES = ("approach", "descend", "close", "lift", "meet", "insert")
SIDE = {"left": -1.0, "right": 1.0}  # which side of the meet point an arm's object stays on
StepHook = Callable[[int, np.ndarray, int], None]
_S = TypeVar("_S")


class Script(Protocol):
    """A task's scripted demonstration: its episode length and its open-loop actions."""

    episode_steps: int

    def actions(self, setup: Setup, start_command: np.ndarray) -> np.ndarray:
        """The (episode_steps, 14) action sequence for a placement."""
        ...


@dataclass(frozen=True)
class GripperCommands:
    """The normalized gripper commands (0 closed .. 1 open) a script gives for open and
    closed (its settings file's `gripper: {open, closed}`)."""

    open: float
    closed: float

    @classmethod
    def from_mapping(cls, raw: dict[str, Any], where: str) -> GripperCommands:
        return cls(float(require(raw, "open", where)), float(require(raw, "closed", where)))


@dataclass(frozen=True)
class GraspSpec:
    arm: str
    grasp_height: float
    grasp_offset: float
    natural_yaw: float


@dataclass(frozen=True)
class DemoConfig:
    episode_steps: int
    meet: np.ndarray
    grasps: dict[str, GraspSpec]
    approach_height: float
    lift_height: float
    pre_insert_gap: float
    insert_gap: float
    gripper: GripperCommands
    phases: dict[str, int]

    @classmethod
    def load(cls, name: str = "demos.yaml") -> DemoConfig:
        raw, steps = script_settings(name)
        w = name
        phases = phase_steps(require(raw, "phases", w), PHASES, steps, f"{w} phases")
        return cls(
            episode_steps=steps,
            meet=np.asarray(require(raw, "meet", w), dtype=float),
            grasps={n: _grasp(n, g) for n, g in require(raw, "objects", w).items()},
            approach_height=float(require(raw, "approach_height", w)),
            lift_height=float(require(raw, "lift_height", w)),
            pre_insert_gap=float(require(raw, "pre_insert_gap", w)),
            insert_gap=float(require(raw, "insert_gap", w)),
            gripper=GripperCommands.from_mapping(require(raw, "gripper", w), f"{w} gripper"),
            phases=phases,
        )

    def actions(self, setup: Setup, start_command: np.ndarray) -> np.ndarray:
        return scripted_actions(setup, start_command, self)


@config_loader
def script_settings(name: str) -> tuple[dict[str, Any], int]:
    """A script's settings file as a mapping, and its `episode_steps`."""
    raw = load_yaml(name)
    return raw, int(require(raw, "episode_steps", name))


def phase_steps(
    raw: dict[str, Any], names: tuple[str, ...], steps: int, where: str
) -> dict[str, int]:
    """The step at which each named phase ends; a ValueError unless they increase and end by
    `steps`."""
    phases = {p: int(require(raw, p, where)) for p in names}
    times = [phases[p] for p in names]
    if times != sorted(times) or len(set(times)) != len(times) or times[-1] > steps:
        raise ValueError(f"{where}: phases must end at increasing steps <= {steps}: {phases}")
    return phases


def _grasp(name: str, raw: dict[str, Any]) -> GraspSpec:
    w = f"demos.yaml objects.{name}"
    return settings_of(GraspSpec, raw, w, arm=arm_setting(raw, w))


def arm_setting(raw: dict[str, Any], where: str) -> str:
    """The `arm` of a settings mapping; a ValueError unless it names an arm."""
    arm = str(require(raw, "arm", where))
    if arm not in ARMS:
        raise ValueError(f"{where}: arm must be one of {ARMS}, got {arm!r}")
    return arm


def settings_of(cls: type[_S], raw: dict[str, Any], where: str, **given: Any) -> _S:
    """A settings dataclass from a mapping: the `given` fields, and each other field the
    number under its own name (a ConfigError names a missing one)."""
    numbers = {
        f.name: float(require(raw, f.name, where)) for f in fields(cls) if f.name not in given
    }
    return cls(**given, **numbers)


@dataclass(frozen=True)
class Waypoint:
    """A gripper-centre pose and gripper command to reach at control step `step`."""

    step: int
    pose: Pose
    gripper: float


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def grasp_yaws(object_yaw: float, natural_yaw: float) -> tuple[float, float]:
    """The two gripper yaws across an object at `object_yaw`, nearest the arm's natural first."""
    options = sorted((object_yaw, object_yaw + math.pi), key=lambda y: abs(_wrap(y - natural_yaw)))
    return options[0], options[1]


def arm_waypoints(
    obj: ObjectPose, rest_z: float, g: GraspSpec, cfg: DemoConfig, yaw: float
) -> list[Waypoint]:
    """The waypoints of one arm after the start pose, for its object lying at `obj`, grasped
    with the gripper at `yaw`."""
    grip = top_down_rotation(yaw)
    centre = np.array([obj.x, obj.y, rest_z])
    # The gripper z axis lies along the object's long axis; the centre stays toward the meet.
    grasp_at = centre - g.grasp_offset * grip[:, 2]
    grasp_at[2] = g.grasp_height
    in_hand = grip.T @ (centre - grasp_at)  # object centre in the gripper frame
    carry = top_down_rotation(g.natural_yaw)  # object's long axis along world x at the meet
    side = SIDE[g.arm]

    def holding(object_x_gap: float) -> Pose:
        target = cfg.meet + np.array([side * object_x_gap, 0.0, 0.0])
        return Pose(target - carry @ in_hand, carry)

    up = np.array([0.0, 0.0, 1.0])
    p, op, cl = cfg.phases, cfg.gripper.open, cfg.gripper.closed
    return [
        Waypoint(p["approach"], Pose(grasp_at + cfg.approach_height * up, grip), op),
        Waypoint(p["descend"], Pose(grasp_at, grip), op),
        Waypoint(p["close"], Pose(grasp_at, grip), cl),
        Waypoint(p["lift"], Pose(grasp_at + cfg.lift_height * up, grip), cl),
        Waypoint(p["meet"], holding(cfg.pre_insert_gap), cl),
        Waypoint(p["insert"], holding(cfg.insert_gap), cl),
    ]


def interpolate(a: Waypoint, b: Waypoint, step: int) -> tuple[Pose, float]:
    """Pose and gripper command at `step` between waypoints a and b."""
    s = min(max((step - a.step) / (b.step - a.step), 0.0), 1.0)
    position = a.pose.position + s * (b.pose.position - a.pose.position)
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix([a.pose.rotation, b.pose.rotation]))
    rotation = slerp([s]).as_matrix()[0]
    return Pose(position, rotation), a.gripper + s * (b.gripper - a.gripper)


class ScriptError(RuntimeError):
    """The script could not be turned into joint targets (an IK failure)."""


def arm_joint_targets(
    arm: str,
    waypoints: list[Waypoint],
    start_q: np.ndarray,
    start_gripper: float,
    steps: int,
    depart: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint targets (steps, 6) and gripper commands (steps,) for steps 1..steps: the start
    pose held until step `depart`, then joint-space interpolation to the first waypoint, then
    IK along the interpolated waypoints."""
    kin = arm_kinematics(arm)
    first = waypoints[0]
    if not 0 <= depart < first.step:
        raise ValueError(f"{arm}: depart step {depart} must be in [0, {first.step})")
    first_q = kin.ik(first.pose, start_q)
    if not first_q.success:
        raise ScriptError(f"{arm}: approach pose unreachable ({first_q.position_error:.4f} m)")
    q_out, g_out = np.empty((steps, 6)), np.empty(steps)
    q = start_q
    for step in range(1, steps + 1):
        if step <= first.step:
            s = max(step - depart, 0) / (first.step - depart)
            q_next = start_q + s * (first_q.q - start_q)
            gripper = start_gripper + s * (first.gripper - start_gripper)
        else:
            pose, gripper = _pose_after_approach(waypoints, step)
            result = kin.ik(pose, q)
            if not result.success:
                raise ScriptError(f"{arm}: IK failed at step {step}: {result.reason}")
            q_next = result.q
        _check_speed(arm, step, q, q_next)
        q = q_next
        q_out[step - 1], g_out[step - 1] = q, gripper
    return q_out, g_out


def _check_speed(arm: str, step: int, q: np.ndarray, q_next: np.ndarray) -> None:
    """A ScriptError where IK would move a joint faster than its velocity limit allows (e.g. a
    wrist unwinding a full turn at its range end)."""
    cfg = cell_config()
    allowed = np.asarray(cfg.velocity_limits) * cfg.control_dt
    too_fast = np.flatnonzero(np.abs(q_next - q) > allowed)
    if too_fast.size:
        j = int(too_fast[0])
        raise ScriptError(
            f"{arm}: {cfg.arm_joints[j]} would move {abs(q_next[j] - q[j]):.3f} rad at step "
            f"{step} (limit {allowed[j]:.4f})"
        )


def _pose_after_approach(waypoints: list[Waypoint], step: int) -> tuple[Pose, float]:
    for a, b in itertools.pairwise(waypoints):
        if step <= b.step:
            return interpolate(a, b, step)
    last = waypoints[-1]
    return last.pose, last.gripper


def scripted_actions(
    setup: Setup, start_command: np.ndarray, cfg: DemoConfig | None = None
) -> np.ndarray:
    """The (episode_steps, 14) action sequence of the scripted insertion for `setup`."""
    cfg = cfg or DemoConfig.load()
    objects = cell_config().objects
    actions = np.empty((cfg.episode_steps, ACTION_SIZE))
    for name, g in cfg.grasps.items():
        q, grip = _arm_plan(setup.pose(name), objects[name].rest_z, g, cfg, start_command)
        actions[:, ARM_JOINTS[g.arm]] = q
        actions[:, GRIPPER[g.arm]] = grip
    return actions


def _arm_plan(
    obj: ObjectPose, rest_z: float, g: GraspSpec, cfg: DemoConfig, start_command: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """One arm's joint targets and gripper commands: the grasp yaw nearest the arm's natural
    one, else the other (e.g. when the first would unwind the wrist at its range end)."""
    options = (arm_waypoints(obj, rest_z, g, cfg, y) for y in grasp_yaws(obj.yaw, g.natural_yaw))
    return first_feasible(g.arm, options, start_command, cfg.episode_steps)


def first_feasible(
    arm: str,
    options: Iterable[list[Waypoint]],
    start_command: np.ndarray,
    steps: int,
    depart: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """The joint targets and gripper commands (arm_joint_targets) of the first of the waypoint
    lists that IK can follow within the limits; a ScriptError with every option's reason."""
    errors = []
    for waypoints in options:
        try:
            return arm_joint_targets(
                arm,
                waypoints,
                start_command[ARM_JOINTS[arm]],
                float(start_command[GRIPPER[arm]]),
                steps,
                depart,
            )
        except ScriptError as exc:
            errors.append(str(exc))
    raise ScriptError("; ".join(errors))


@dataclass
class EpisodeResult:
    """One scripted episode: what was commanded, the reward after each step, success."""

    setup: Setup
    actions: np.ndarray
    rewards: np.ndarray
    wall_time: float
    failure: str = ""
    qpos: np.ndarray = field(default_factory=lambda: np.empty((0, ACTION_SIZE)))
    succeeded: bool = False  # the cell's task success rule held (Cell.success)

    @property
    def max_reward(self) -> int:
        return int(self.rewards.max()) if self.rewards.size else 0

    @property
    def success(self) -> bool:
        return not self.failure and self.succeeded

    @property
    def first_success_step(self) -> int | None:
        hits = np.flatnonzero(self.rewards >= 4)
        return int(hits[0]) + 1 if hits.size else None


def run_episode(
    cell: Cell,
    setup: str,
    seed: int,
    cfg: Script | None = None,
    on_step: StepHook | None = None,
) -> EpisodeResult:
    """Reset `cell` to (setup, seed) of its task's demonstrations' placement stream and run the
    script (see run_placement)."""
    placement = sample_setup(setup, seed, "demonstrations", cell.task.name)
    return run_placement(cell, placement, cfg, on_step)


def run_placement(
    cell: Cell,
    placement: Setup,
    cfg: Script | None = None,
    on_step: StepHook | None = None,
) -> EpisodeResult:
    """Reset `cell` to `placement` and run the script (default: the cell's task's, as
    config/tasks.yaml names it) for the whole episode.

    `on_step(step, action, reward)` is called after every control step (e.g. by a recorder).
    An IK failure while planning gives a failed result with `failure` saying why.
    """
    if cfg is None:
        from svip.demos.scripts import task_script  # the registry imports this module

        cfg = task_script(cell.task)
    started = time.perf_counter()
    cell.reset_to(placement)
    try:
        actions = cfg.actions(placement, cell.start_command)
    except ScriptError as exc:
        empty = np.empty((0, ACTION_SIZE))
        elapsed = time.perf_counter() - started
        return EpisodeResult(placement, empty, np.empty(0, int), elapsed, failure=str(exc))
    rewards = np.empty(len(actions), dtype=int)
    qpos = np.empty_like(actions)
    for i, action in enumerate(actions):
        rewards[i] = cell.step(action)
        qpos[i] = cell.qpos()
        if on_step is not None:
            on_step(i + 1, action, int(rewards[i]))
    elapsed = time.perf_counter() - started
    return EpisodeResult(placement, actions, rewards, elapsed, qpos=qpos, succeeded=cell.success)
