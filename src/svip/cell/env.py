"""Cell: the simulated ALOHA cell running one task (config/tasks.yaml: the insertion by
default, or the handoff), with 50 Hz joint-position control.

Action (14 numbers): [left 6 joint targets, left gripper, right 6 joint targets, right gripper],
gripper 0 = closed, 1 = open (mapped onto the finger actuators' range, cell.yaml `gripper`).
One step holds the command for `physics_substeps` MuJoCo steps (10 x 0.002 s = 0.02 s).

Every command is checked before it touches the simulation: length 14 and finite (else
ValueError, always), joint targets within the model's joint ranges, grippers within [0, 1], and
each joint target within velocity_limit * dt of the previous target (the start pose after a
reset). With `on_limit="reject"` (default) a command that breaks a limit raises
CommandRejected (a ValueError) and nothing moves; with `on_limit="clip"` it is clipped into the
limits and applied.

`model` and `data` belong to the scene variant of the last reset (the task's MJCF; a placement
with a pole, as in the `unsafe` setup, uses the variant with the pole): read `cell.model` /
`cell.data` after each reset, do not keep them across resets.

`InsertionCell` is the same class under its former name, kept for the some sixty call sites
(tests, benchmarks, bridge) that build the default task's cell.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from svip.action_layout import ACTION_SIZE, ARM_JOINTS, ARMS, GRIPPER, with_grippers
from svip.cell.cell_config import CellConfig, cell_config
from svip.cell.layout import (
    ArmLayout,
    arm_layout,
    command_limits,
    object_geom_ids,
    object_names,
)
from svip.cell.reward import MAX_REWARD, TaskReward, contact_pairs, rule_reward
from svip.cell.scene import SceneVariant, build_model, mjcf_bodies
from svip.cell.setups import ObjectPose, Setup, sample_setup
from svip.cell.tasks import TaskSpec, task_spec
from svip.control.limits import LIMIT_MODES
from svip.control.limits import CommandRejected as CommandRejected  # its callers import it here


@dataclass(frozen=True)
class ObjectState:
    """Simulator truth of an object (for tests and the scripted demonstrator only)."""

    position: np.ndarray
    quaternion: np.ndarray  # w, x, y, z


def yaw_quaternion(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


class Cell:
    """The bimanual cell of one task: reset to (setup, seed) of the task's setups, step
    14-number actions, read the task's reward and whether it has succeeded since the reset."""

    def __init__(
        self,
        on_limit: str = "reject",
        config: CellConfig | None = None,
        scene: SceneVariant | None = None,
        task: str | TaskSpec | None = None,
    ) -> None:
        """`task` is a task of config/tasks.yaml (None: the default, the insertion); its MJCF is
        the scene's, and its fixtures (the combined task's bin) are in every scene of it.
        `scene` picks the optional pads and added fixed objects; an added free object is in
        the scene whenever a placement places it (the pole of `unsafe`, the cube of
        `combined`)."""
        if on_limit not in LIMIT_MODES:
            raise ValueError(f"on_limit must be one of {LIMIT_MODES}, got {on_limit!r}")
        self.on_limit = on_limit
        self.cfg = config or cell_config()
        self.task = task if isinstance(task, TaskSpec) else task_spec(task)
        scene = scene or SceneVariant()
        self.scene = replace(
            scene, mjcf=self.task.mjcf, objects=(*scene.objects, *self.task.fixtures)
        )
        self.velocity_limits = np.asarray(self.cfg.velocity_limits)
        self.setup: Setup | None = None
        # called after every control step (the evaluation's referee watches contacts there)
        self.step_hooks: list[Callable[[], None]] = []
        self._use_variant(self.scene)
        self._place_start_pose()

    # --- model bookkeeping -------------------------------------------------------------------
    def _use_variant(self, variant: SceneVariant) -> None:
        if getattr(self, "variant", None) == variant:
            return
        self.variant = variant
        self.model = build_model(variant)
        self.data = mujoco.MjData(self.model)
        self.arms: dict[str, ArmLayout] = {a: arm_layout(self.model, self.cfg, a) for a in ARMS}
        self.limits = command_limits(self.arms, self.cfg, self.on_limit)
        self.object_names: tuple[str, ...] = object_names(self.model, self.cfg)
        # each judged skill's reward (tasks.yaml), the completing skill's first; a rule whose
        # geoms this scene lacks (the combined task's cube before a placement adds it) holds
        # nowhere in it
        self.skill_rewards: dict[str, TaskReward] = {}
        for rule in self.task.rules:
            try:
                self.skill_rewards[rule.skill] = rule_reward(self.model, self.cfg, rule)
            except KeyError:  # mujoco: no geom of that name in this model
                continue
        self.task_reward: TaskReward | None = self.skill_rewards.get(self.task.skill)
        # control steps each success rule must hold in a row (its success_hold_s)
        self._hold_steps = {
            r.skill: max(1, round(r.success_hold_s / self.cfg.control_dt)) for r in self.task.rules
        }

    def object_geom_ids(self, name: str) -> tuple[int, ...]:
        """Geom ids of an object of the current scene ('peg', 'socket', 'pole')."""
        return object_geom_ids(self.model, self.cfg, name)

    def _object_qpos_adr(self, name: str) -> int:
        joint = self.cfg.objects[name].joint
        if joint is None:
            raise ValueError(f"object {name!r} is fixed (no joint in objects.yaml): not placed")
        return int(self.model.jnt_qposadr[self.model.joint(joint).id])

    def rest_z(self, name: str) -> float:
        """Height of an object's centre when it rests on the table."""
        return self.cfg.objects[name].rest_z

    # --- reset -------------------------------------------------------------------------------
    @property
    def start_command(self) -> np.ndarray:
        """The 14-number command that holds the start pose."""
        g = self.normalize_gripper(self.cfg.start_fingers[0])
        return with_grippers(np.tile(self.cfg.start_arm, len(ARMS)), g)

    def _place_start_pose(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        for arm in self.arms.values():
            self.data.qpos[arm.qpos_adr] = self.cfg.start_arm
            self.data.qpos[arm.finger_qpos_adr] = self.cfg.start_fingers
        self._command = self.start_command
        self._apply_ctrl(self._command)
        self.step_count = 0
        self.max_reward = 0
        self._done: set[str] = set()  # skills whose success rule has held since the reset
        self._streak = dict.fromkeys(self._hold_steps, 0)

    def _place_object(self, name: str, pose: ObjectPose) -> None:
        adr = self._object_qpos_adr(name)
        z = self.rest_z(name) if pose.z is None else pose.z
        self.data.qpos[adr : adr + 3] = [pose.x, pose.y, z]
        self.data.qpos[adr + 3 : adr + 7] = pose.quaternion()

    def set_down(self, name: str, pose: ObjectPose) -> None:
        """Set a free object down on the table at `pose`, at rest (a world fault's doing:
        svip.cell.world_faults)."""
        self._place_object(name, pose)
        joint = self.model.joint(self.cfg.objects[name].joint).id
        dof = int(self.model.jnt_dofadr[joint])
        self.data.qvel[dof : dof + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def reset(self, setup: str, seed: int, stream: str = "evaluation") -> Setup:
        """Start pose, objects placed as the task's setup `setup` with `seed` (of the placement
        `stream`, svip.cell.setups); returns that placement."""
        placement = sample_setup(setup, seed, stream, self.task.name)
        self.reset_to(placement)
        return placement

    def _variant_of(self, placement: Setup) -> SceneVariant:
        """The scene with the added objects that the placement places (the pole of `unsafe`):
        the scene's fixed added objects stay, its free ones come with the placement."""
        objects = self.cfg.objects
        own = mjcf_bodies(self.task.mjcf)
        fixed = [n for n in self.scene.objects if not objects[n].free]
        fixed += placement.fixtures  # the setup's own (the wedge of `tilted`)
        placed = [
            n
            for n in placement.objects
            if objects[n].added is not None and objects[n].body not in own
        ]
        return replace(self.scene, objects=(*fixed, *placed))

    def reset_to(self, placement: Setup) -> None:
        """Start pose with the objects of a given placement (one of this cell's task)."""
        if placement.task != self.task.name:
            raise ValueError(
                f"placement {placement.name!r} seed {placement.seed} is task "
                f"{placement.task!r}'s; this cell runs task {self.task.name!r}"
            )
        self._use_variant(self._variant_of(placement))
        self._place_start_pose()
        for name, pose in placement.objects.items():
            self._place_object(name, pose)
        mujoco.mj_forward(self.model, self.data)
        self._settle(placement.settle_s)
        self.setup = placement

    def _settle(self, seconds: float) -> None:
        """Let the placed objects come to rest (a setup's settle_s: an object leaning on a
        fixture, placed by geometry, sinks into its soft contacts), the arms holding the start
        command; the episode then starts at time 0 with no control step counted."""
        steps = round(seconds / self.model.opt.timestep)
        if steps <= 0:
            return
        mujoco.mj_step(self.model, self.data, nstep=steps)
        self.data.time = 0.0
        mujoco.mj_forward(self.model, self.data)

    # --- a state saved and restored (svip.cell.bridge_state) ----------------------------------
    def physics_state(self) -> np.ndarray:
        """The simulation's integration state (MuJoCo's mjSTATE_INTEGRATION: time, qpos, qvel,
        act, warm start, ctrl, applied forces, mocap, ...), enough to go on from it exactly."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state, spec)
        return state

    def episode_record(self) -> dict:
        """What the episode counted so far besides the physics: the control steps, the last
        applied command, the success rules' latches (the referee's; only a restored bridge
        reads them back)."""
        return {
            "control_steps": self.step_count,
            "command": self._command.tolist(),
            "max_reward": self.max_reward,
            "done": sorted(self._done),
            "streak": dict(self._streak),
        }

    def restore(self, physics: np.ndarray, record: dict, advance_steps: int = 0) -> None:
        """Go on from a saved `physics_state` and `episode_record` of this cell's current scene
        variant (reset to the same placement first), the clock and the step counter then moved
        on by `advance_steps` control steps with nothing moving. ValueError when the state's
        size is not this model's."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        size = mujoco.mj_stateSize(self.model, spec)
        physics = np.asarray(physics, dtype=np.float64)
        if physics.shape != (size,):
            raise ValueError(f"a physics state of {physics.size} numbers, this model's has {size}")
        command = np.asarray(record["command"], dtype=np.float64)
        if command.shape != (ACTION_SIZE,) or not np.all(np.isfinite(command)):
            raise ValueError(f"the saved command must be {ACTION_SIZE} finite numbers")
        mujoco.mj_setState(self.model, self.data, physics, spec)
        self.data.time += advance_steps * self.cfg.control_dt
        mujoco.mj_forward(self.model, self.data)
        self._command = command
        self.step_count = int(record["control_steps"]) + int(advance_steps)
        self.max_reward = int(record["max_reward"])
        self._done = {s for s in record["done"] if s in self._hold_steps}
        self._streak = {s: int(record["streak"].get(s, 0)) for s in self._hold_steps}

    # --- commands ----------------------------------------------------------------------------
    def normalize_gripper(self, finger_position: float) -> float:
        closed, opened = self.cfg.gripper_closed, self.cfg.gripper_open
        return (finger_position - closed) / (opened - closed)

    def finger_target(self, normalized: float) -> float:
        closed, opened = self.cfg.gripper_closed, self.cfg.gripper_open
        return closed + normalized * (opened - closed)

    def _apply_ctrl(self, command: np.ndarray) -> None:
        for name, arm in self.arms.items():
            self.data.ctrl[arm.actuator_ids] = command[ARM_JOINTS[name]]
            finger = self.finger_target(command[GRIPPER[name]])
            self.data.ctrl[arm.finger_actuator_ids] = [finger, -finger]

    def checked_command(self, action: np.ndarray) -> np.ndarray:
        """The command to apply for `action`, after every check (see the module docstring;
        the checks are svip.control.limits', the real cell's adapter applies the same)."""
        return self.limits.checked_command(action, self._command)

    def step(self, action: np.ndarray) -> int:
        """Check and hold one command for a control period; returns the reward after it."""
        command = self.checked_command(action)
        self._command = command
        self._apply_ctrl(command)
        mujoco.mj_step(self.model, self.data, nstep=self.cfg.physics_substeps)
        self.step_count += 1
        pairs = contact_pairs(self.data)
        reward = 0 if self.task_reward is None else self.task_reward.reward(pairs)
        self.max_reward = max(self.max_reward, reward)
        # every success rule asks for its reward's 4 (svip.cell.reward); it latches once it held
        # for its success_hold_s (the handoff: a cube the left finger brushes as it falls from
        # the opened right gripper is not handed over)
        for skill, rule in self.skill_rewards.items():
            if skill in self._done:
                continue
            r = reward if rule is self.task_reward else rule.reward(pairs)
            holds = r >= MAX_REWARD and rule.succeeded(pairs, r)
            self._streak[skill] = self._streak[skill] + 1 if holds else 0
            if self._streak[skill] >= self._hold_steps[skill]:
                self._done.add(skill)
        for hook in self.step_hooks:
            hook()
        return reward

    # --- observation -------------------------------------------------------------------------
    @property
    def command(self) -> np.ndarray:
        """The last applied command (the start pose's after a reset)."""
        return self._command.copy()

    @property
    def time(self) -> float:
        return float(self.data.time)

    def qpos(self) -> np.ndarray:
        """14 numbers in the action layout: joint positions, grippers normalized."""
        out = np.empty(ACTION_SIZE)
        for name, arm in self.arms.items():
            out[ARM_JOINTS[name]] = self.data.qpos[arm.qpos_adr]
            out[GRIPPER[name]] = self.normalize_gripper(self.data.qpos[arm.finger_qpos_adr[0]])
        return out

    def qvel(self) -> np.ndarray:
        """14 numbers: joint velocities, gripper (left finger) velocity normalized."""
        out = np.empty(ACTION_SIZE)
        span = self.cfg.gripper_open - self.cfg.gripper_closed
        for name, arm in self.arms.items():
            out[ARM_JOINTS[name]] = self.data.qvel[arm.dof_adr]
            out[GRIPPER[name]] = self.data.qvel[arm.finger_dof_adr[0]] / span
        return out

    def arm_qpos(self, arm: str) -> np.ndarray:
        """The six joint positions of one arm."""
        return self.data.qpos[self.arms[arm].qpos_adr].copy()

    def gripper_centre(self, arm: str) -> np.ndarray:
        """World position of an arm's gripper-centre site (forward kinematics of the state)."""
        return self.data.site_xpos[self.arms[arm].site_id].copy()

    def object_state(self, name: str) -> ObjectState:
        """Simulator truth of an object's pose (tests and the scripted demonstrator only)."""
        adr = self._object_qpos_adr(name)
        q = self.data.qpos
        return ObjectState(q[adr : adr + 3].copy(), q[adr + 3 : adr + 7].copy())

    def reward(self) -> int:
        """The task's contact-pair reward 0..4 of the current state."""
        if self.task_reward is None:
            return 0
        return self.task_reward.reward(contact_pairs(self.data))

    def success_steps_pending(self) -> int:
        """Control steps a success rule must go on holding before it counts, when it holds now
        but not yet for its success_hold_s (the most of any rule); 0 when none is pending."""
        pending = [
            self._hold_steps[s] - n for s, n in self._streak.items() if n and s not in self._done
        ]
        return max(pending, default=0)

    def skill_done(self, skill: str) -> bool:
        """Whether a judged skill's success rule held since the last reset, for its
        success_hold_s; a ValueError names the skills the task judges."""
        self.task.rule(skill)  # a skill the task does not judge is an error
        return skill in self._done

    @property
    def success(self) -> bool:
        """Every judged skill's success rule held since the last reset, each for its
        success_hold_s (the insertion: reward 4 reached; the handoff: reward 4 with the right
        gripper let go, for 0.5 s)."""
        return len(self._done) == len(self._hold_steps)


# The former name (see the module docstring).
InsertionCell = Cell
