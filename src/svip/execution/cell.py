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

from svip.action_layout import ARM_JOINT_INDICES, ARM_JOINTS, ARMS, GRIPPER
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

    def run_trajectories(self, trajectories: Mapping[str, JointTrajectory]) -> None:
        """Several arms' trajectories started together and run to their ends (both arms
        carrying a joined pair)."""
        ...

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
    # consecutive frames an effect must be seen in (one may be lucky); None: effects.yaml's
    # watch_frames, the count the scene graph monitor watches with through the graph (a
    # count of 2 set here had in-process trials judged otherwise than the graph's)
    effect_frames: int | None = None
    # An observation waits this long (simulated s, the arms holding) for a camera frame that
    # does not come; then the cell is lost (CellLost). The graph's cell waits 20 s (wall).
    frame_wait_s: float = 10.0
    # Arms that move less than still_rad (every joint) over still_s while a policy runs stood
    # still: said once per run (a stalled policy; its deadline stands)
    still_s: float = 1.0
    still_rad: float = 0.002
    # The cell's command held while the policy's action is this far from it (rad, some arm
    # joint): the cell is not taking the actions (a stalled stream). The policy waits, its
    # action offered again each step (once taken it goes on from there: resumed at its own
    # later actions, the arms jumped and both objects dropped), and an effect seen meanwhile
    # is not counted (the arms stopped short: a stall mid-insertion had the peg, within the
    # held account's margin of inserted, taken for inserted)
    ignored_rad: float = 0.001
    on_event: Callable[[str], None] | None = None  # what the cell noticed (the executive's log)
    # The objects the trial's setup places (its list, as an operator knows what is on the
    # table, not where): the first observation takes more frames while one is not seen
    expected: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.camera = self.bridge.trial_camera(self.profile, self.seed)
        self.evidence = self.bridge.perception.object_evidence()
        self._observed = False
        self.control_steps = 0
        self.policy_steps = 0  # of the last run_policy (without bringing the command back)

    def observe(self) -> tuple[PlanningScene, Perception]:
        self._wait_for_frames()
        # frames fused with the trial's earlier ones; more frames at the trial's first
        # observation, while an object seen before is missed (the cell stands still), and at
        # the first while an expected object is not seen yet (the realistic segmenter lost a
        # thin peg far from the image's centre in the first 6 of 7 frames of a still cell,
        # and the plan had no peg); one seen in none of them is left out of the scene
        config = self.bridge.perception
        first = not self._observed
        frames = config.evidence.first_frames if first else 1
        extra = config.evidence.extra_frames + (config.evidence.first_extra_frames if first else 0)
        self._observed = True
        grippers = gripper_poses(self.bridge.joint_positions())
        for k in range(frames + extra):
            raw = perceive(self.camera.capture(self.bridge.capture), config)
            seen = self.evidence.update(raw, grippers)
            unseen = first and any(seen.object_centres.get(n) is None for n in self.expected)
            if k + 1 >= frames and not self.evidence.missing(raw) and not unseen:
                break
        return PlanningScene.from_perception(seen, self.bridge.joint_positions()), seen

    def _wait_for_frames(self) -> None:
        """No camera frame now: the arms hold their commands while the cell steps on, until
        one comes (said, with how long it took) or frame_wait_s has passed (CellLost)."""
        if not self.bridge.frames_lost():
            return
        start = self.bridge.cell.time
        while self.bridge.frames_lost():
            if self.bridge.cell.time - start >= self.frame_wait_s:
                raise CellLost(f"no camera frame for {self.frame_wait_s:.0f} s")
            self.bridge.step()
            self.control_steps += 1
        self._say(f"no camera frame: waited {self.bridge.cell.time - start:.1f} s for one")

    def _say(self, text: str) -> None:
        if self.on_event is not None:
            self.on_event(text)

    def joint_positions(self) -> np.ndarray:
        return self.bridge.joint_positions()

    def run_trajectory(self, arm: str, trajectory: JointTrajectory) -> None:
        self.run_trajectories({arm: trajectory})

    def run_trajectories(self, trajectories: Mapping[str, JointTrajectory]) -> None:
        for arm, trajectory in trajectories.items():  # all start at this control step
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
        watch = (
            EffectWatch.from_settings(effect, load_effect_settings(), self.effect_frames)
            if effect is not None
            else None
        )
        steps = round(timeout_s / self.bridge.cell.cfg.control_dt)
        clouds: list[np.ndarray] = []
        unseen = set(objects)  # not seen yet in this run
        observed = False
        still = StillWatch(round(self.still_s / self.bridge.cell.cfg.control_dt), self.still_rad)
        blind = None  # when the camera's frames stopped in this run (simulated s)
        ignored = False  # the cell did not take the policy's last action (`pending`)
        pending = None
        for k in range(steps):
            if still.update(self.bridge.joint_positions()):
                self._say(f"the arms stood still {self.still_s:.1f} s while the policy ran")
            lost = self.bridge.frames_lost()
            if lost and blind is None:
                blind = self.bridge.cell.time
            elif not lost and blind is not None:  # the policy acted on its last view meanwhile
                self._say(f"no camera frame for {self.bridge.cell.time - blind:.1f} s mid-skill")
                blind = None
            if (k % self.camera_period_steps == 0 or unseen) and not lost:
                scene, seen = self.observe()
                clouds = [seen.object_clouds.get(o, np.zeros((0, 3))) for o in objects]
                unseen -= {o for o, c in zip(objects, clouds, strict=True) if len(c)}
                held = None
                if account is not None:
                    scene, held = account(scene)
                if watch is not None and ignored:
                    watch.streak = 0
                elif watch is not None and k > 0 and watch.update(scene, held):
                    observed = True
                    break
            if unseen:  # nothing to act on yet: the command holds
                self.bridge.step()
                self.control_steps += 1
                continue
            if ignored:  # not taken: offered again, the policy waits (no jump once taken)
                action = pending
            else:
                action = policy.step(self.bridge.joint_positions(), clouds)
                self.policy_steps += 1
            before = self.bridge.cell.command.copy()
            self.bridge.submit_action(action)  # checked (clipped in 'clip' mode) by the cell
            self.bridge.step()
            self.control_steps += 1
            now = self.bridge.cell.command
            off = np.abs(np.asarray(action, dtype=np.float64) - now)[ARM_JOINT_INDICES]
            was = ignored
            ignored = bool(np.array_equal(now, before) and off.max() > self.ignored_rad)
            pending = action
            if ignored != was:
                self._say(
                    "the cell holds its command against the policy's actions: the policy waits, "
                    "no effect counted meanwhile"
                    if ignored
                    else "the cell takes the policy's actions again"
                )
        self.hold()
        return observed

    def hold(self, tolerance: float = 1e-3, speed: float = 0.5) -> None:
        """Bring each arm's command onto where the arm is, for arms more than `tolerance` rad
        off it in some joint (see `hold_trajectories`)."""
        command, q = self.bridge.cell.command, self.bridge.joint_positions()
        limits = np.asarray(self.bridge.cell.velocity_limits)
        ranges = self.bridge.cell.limits
        for arm, trajectory in hold_trajectories(
            command, q, limits, speed, tolerance, ranges=(ranges.lower, ranges.upper)
        ):
            self.run_trajectory(arm, trajectory)


class CellLost(RuntimeError):
    """The cell stopped delivering what the executive senses by (camera frames)."""


class StillWatch:
    """Whether the arms have stood still: every joint within `rad` of where it was `steps`
    updates ago. True once per stillness (again only after the arms moved)."""

    def __init__(self, steps: int, rad: float) -> None:
        self.steps, self.rad = max(1, int(steps)), float(rad)
        self.since: np.ndarray | None = None
        self.count = 0
        self.said = False

    def update(self, q: np.ndarray) -> bool:
        q = np.asarray(q, dtype=np.float64)[ARM_JOINT_INDICES]
        if self.since is None or np.max(np.abs(q - self.since)) > self.rad:
            self.since, self.count, self.said = q, 0, False
            return False
        self.count += 1
        if self.count >= self.steps and not self.said:
            self.said = True
            return True
        return False


def hold_trajectories(
    command: np.ndarray,
    q: np.ndarray,
    velocity_limits: np.ndarray,
    speed: float = 0.5,
    tolerance: float = 1e-3,
    ranges: tuple[Mapping[str, np.ndarray], Mapping[str, np.ndarray]] | None = None,
) -> list[tuple[str, JointTrajectory]]:
    """Trajectories that bring each arm's command (14) onto its measured joints q (14): a
    stopped policy may leave the command pushing toward a target the arm cannot reach, and the
    next trajectory starts from the measured joints. Within the arm's velocity limits (6);
    the grippers keep their commands; arms within `tolerance` (rad, every joint) get none.

    `ranges` (lower, upper: six joint bounds per arm): the target is the measured joints
    clipped onto them. A contact can push a joint past its range (MuJoCo's joint limits are
    soft: a right wrist_angle held past its upper end by a placed cube); a hold onto it was a
    trajectory the cell refuses, and the ValueError ended the trial. Held at the range's end,
    the joint limit brings the arm back once the contact lets go, and a trajectory from an arm
    still past its range is refused where the executive runs it (a failed step: a replan)."""
    from svip.primitives import timed

    command, q = np.asarray(command, dtype=float), np.asarray(q, dtype=float)
    out = []
    for arm in ARMS:
        joints, grip = ARM_JOINTS[arm], GRIPPER[arm]
        target = q[joints]
        if ranges is not None:
            target = np.clip(target, ranges[0][arm], ranges[1][arm])
        if np.max(np.abs(command[joints] - target)) < tolerance:
            continue
        path = np.vstack([command[joints], target])
        out.append((arm, timed(path, command[grip], np.asarray(velocity_limits), speed)))
    return out
