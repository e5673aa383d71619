"""The cell as the executive sees it: observe (perception + joints), run a joint trajectory,
stream a learned policy's actions until the skill's effect is observed. `InProcessCell` drives
the simulated cell directly (the evaluation default); the ROS executive drives the same calls
through the bridge node.

Like the real puppets, a cell tells the executive nothing but joints and camera frames: whether
a skill did what it should is seen in perception (svip.skills.effects), never read from the
simulator (its reward and success are the evaluation referee's, svip.evaluation.referee)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from svip.action_layout import ARM_JOINTS, ARMS, GRIPPER
from svip.cell.bridge import CellBridge
from svip.cell.kinematics import gripper_poses
from svip.control import JointTrajectory
from svip.perception.clouds import Perception, perceive
from svip.perception.profiles import PerceptionProfile
from svip.planning.scene import PlanningScene

if TYPE_CHECKING:
    from svip.skills.effects import SkillEffect


# A perceived scene -> the scene as the robot's held account corrects it, and the held objects'
# world poses (object -> (7,)); svip.execution.held.HeldObjects.account.
Account = Callable[[PlanningScene], tuple[PlanningScene, Mapping[str, np.ndarray]]]


class PolicyStepper(Protocol):
    def reset(self, seed: int | None = None) -> None: ...

    def step(self, proprio: np.ndarray, clouds: list[np.ndarray]) -> np.ndarray: ...


class CellInterface(Protocol):
    def observe(self) -> tuple[PlanningScene, Perception]: ...

    def joint_positions(self) -> np.ndarray: ...

    def run_trajectory(self, arm: str, trajectory: JointTrajectory) -> None: ...

    def run_policy(
        self,
        policy: PolicyStepper,
        objects: tuple[str, ...],
        timeout_s: float,
        seed: int,
        effect: SkillEffect | None = None,
        account: Account | None = None,
    ) -> bool: ...

    def hold(self, tolerance: float = 1e-3) -> None: ...


@dataclass
class InProcessCell:
    """The simulated cell in this process, lock-stepped: a trajectory runs to its end (and the
    arm settles), a policy runs until its skill's effect is seen in `effect_frames`
    consecutive camera frames, or its time is up."""

    bridge: CellBridge
    # what the camera and segmenter deliver (None: the `ideal` profile of the bridge's
    # perception config); its errors are drawn from `seed`
    profile: PerceptionProfile | None = None
    seed: int = 0
    camera_period_steps: int = 5  # perception at 10 Hz while a policy runs
    effect_frames: int = 2  # consecutive frames an effect must be seen in (one may be lucky)

    def __post_init__(self) -> None:
        self.camera = self.bridge.trial_camera(self.profile, self.seed)
        self.evidence = self.bridge.perception.object_evidence()
        self._observed = False
        self.control_steps = 0
        self.policy_steps = 0  # of the last run_policy (without bringing the command back)

    def observe(self) -> tuple[PlanningScene, Perception]:
        # frames fused with the trial's earlier ones; more frames at the trial's first
        # observation and while an object seen before is missed (the cell stands still)
        config = self.bridge.perception
        frames = 1 if self._observed else config.evidence.first_frames
        self._observed = True
        grippers = gripper_poses(self.bridge.joint_positions())
        for k in range(frames + config.evidence.extra_frames):
            raw = perceive(self.camera.capture(self.bridge.capture), config)
            seen = self.evidence.update(raw, grippers)
            if k + 1 >= frames and not self.evidence.missing(raw):
                break
        return PlanningScene.from_perception(seen, self.bridge.joint_positions()), seen

    def joint_positions(self) -> np.ndarray:
        return self.bridge.joint_positions()

    def run_trajectory(self, arm: str, trajectory: JointTrajectory) -> None:
        self.bridge.submit_trajectory(arm, trajectory)
        while self.bridge.busy():
            self.bridge.step()
            self.control_steps += 1

    def run_policy(
        self,
        policy: PolicyStepper,
        objects: tuple[str, ...],
        timeout_s: float,
        seed: int,
        effect: SkillEffect | None = None,
        account: Account | None = None,
    ) -> bool:
        """Stream the policy's actions until `effect` is observed (True) or `timeout_s` of
        simulated time has passed (False; without an effect it always runs to the deadline).
        `account` gives each perceived scene the robot's held account (the corrected scene and
        the held objects' poses, svip.execution.held) that the effect is judged on.
        Until every object has been seen in this run the policy gets no step and the arms hold
        their commands (as the policy runner node waits for its observations); the camera is
        then read every step."""
        from svip.skills.effects import EffectWatch, load_effect_settings

        policy.reset(seed)
        self.policy_steps = 0
        still = load_effect_settings().still_m
        watch = EffectWatch(effect, self.effect_frames, still) if effect is not None else None
        steps = round(timeout_s / self.bridge.cell.cfg.control_dt)
        clouds: list[np.ndarray] = []
        unseen = set(objects)  # not seen yet in this run
        observed = False
        for k in range(steps):
            if k % self.camera_period_steps == 0 or unseen:
                scene, seen = self.observe()
                clouds = [seen.object_clouds.get(o, np.zeros((0, 3))) for o in objects]
                unseen -= {o for o, c in zip(objects, clouds, strict=True) if len(c)}
                held = None
                if account is not None:
                    scene, held = account(scene)
                if watch is not None and k > 0 and watch.update(scene, held):
                    observed = True
                    break
            if unseen:  # nothing to act on yet: the command holds
                self.bridge.step()
                self.control_steps += 1
                continue
            action = policy.step(self.bridge.joint_positions(), clouds)
            self.bridge.submit_action(action)  # checked (clipped in 'clip' mode) by the cell
            self.bridge.step()
            self.control_steps += 1
            self.policy_steps += 1
        self.hold()
        return observed

    def hold(self, tolerance: float = 1e-3, speed: float = 0.5) -> None:
        """Bring each arm's command onto where the arm is, for arms more than `tolerance` rad
        off it in some joint (see `hold_trajectories`)."""
        command, q = self.bridge.cell.command, self.bridge.joint_positions()
        limits = np.asarray(self.bridge.cell.velocity_limits)
        for arm, trajectory in hold_trajectories(command, q, limits, speed, tolerance):
            self.run_trajectory(arm, trajectory)


def hold_trajectories(
    command: np.ndarray,
    q: np.ndarray,
    velocity_limits: np.ndarray,
    speed: float = 0.5,
    tolerance: float = 1e-3,
) -> list[tuple[str, JointTrajectory]]:
    """Trajectories that bring each arm's command (14) onto its measured joints q (14): a
    stopped policy may leave the command pushing toward a target the arm cannot reach, and the
    next trajectory starts from the measured joints. Within the arm's velocity limits (6);
    the grippers keep their commands; arms within `tolerance` (rad, every joint) get none."""
    from svip.primitives import timed

    command, q = np.asarray(command, dtype=float), np.asarray(q, dtype=float)
    out = []
    for arm in ARMS:
        joints, grip = ARM_JOINTS[arm], GRIPPER[arm]
        if np.max(np.abs(command[joints] - q[joints])) < tolerance:
            continue
        path = np.vstack([command[joints], q[joints]])
        out.append((arm, timed(path, command[grip], np.asarray(velocity_limits), speed)))
    return out
