"""The policy runner (node `policy_runner`): runs the learned bimanual policy pi of a skill
(`skill`), or of several (`skills`, each from its own folder: the combined task's insert and
handoff), one run at a time.

Action run_skill (svip_msgs/action/RunSkill: skill, timeout_s, seed): streams actions at
rate_hz (std_msgs/Float64MultiArray, 14 numbers, topic `action`, QoS COMMAND) to the bridge,
computed by svip.learning.policy.PolicyRunner from the latest `joint_states` (the 14 joints in
the action layout) and the object clouds cut by label out of `perception/points` (the
segmented cloud, in frame `world`, or in the camera's optical frame, brought into the world by
/top/camera_pose: svip_ros.frames; each object's label as config/objects.yaml declares it, e.g.
peg 5, socket 6).
An object not in the latest cloud keeps its last seen points.

Each action is computed as in the in-process cell, one per control step from what that step
shows: from a joint state newer (its stamp, the cell's clock) than the one the last action was
computed from, and with the newest cloud's frame taken no more than max_view_age_s before it.
Otherwise no action goes out and the run waits, its deadline moved on by the wait, up to
max_wait_s of wall time in a run (then it acts on what it has). Why: the policy's input is
its last two joint states and the clouds; in process they are a control step apart and the
frame 0.06-0.14 s old (the realistic profile's latency, the 10 Hz camera). Through the
lock-stepped graph, which steps once per action as fast as actions come, on a loaded machine
the runner's ticks read the same joint state twice or skipped steps and its views were a
median 0.16 s (up to 0.32 s) old at the monitor, 2 in 5 frames skipped; the peg came to the
pin slowly, stopping on the way, and the effect watch read a stop 14-19 mm short as a jam
(docs/decisions.md, "The graph's insertion, stepped and watched as in process"). A
lock-stepped bridge does not step while the runner waits; a real-time one (the real cell)
holds the last command. It stops when
- the scene graph monitor reports the sub-goal (`subgoal`, sent to its wait_for_subgoal action:
  by default `(DoneBiOp insert)`, the skill's observable effect seen in perception), reason
  "subgoal";
- the deadline passes (reason "deadline", timed_out), or the goal is canceled;
- joint_states stop coming for max_joint_age_s (reason "error": the bridge is lost; actions
  from the last joints seen would reach a bridge that comes back in another state, so none go
  out and the arms hold their last command).
Like the executive, it never asks the simulator whether the task succeeded (a real cell cannot
say): the bridge's referee is the evaluation's alone.
Gripper commands are clipped into [0, 1] (clip_grippers); joint targets are the bridge's to check.
Feedback (steps, elapsed) every feedback_period_s, after the action then due (by the clock,
not by actions: a slow chunk inference still shows progress). One run at a time (another goal is
rejected). A bad goal (unknown skill, negative or too long timeout, a seed outside
0..svip.seeds.MAX_SEED: numpy's generator takes no negative one) is aborted with a message;
the node keeps serving. A missing checkpoint stops the node at start-up with an error naming it.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray

from svip.action_layout import GRIPPERS
from svip.cell.objects import object_registry
from svip.learning.policy import BimanualPolicy, PolicyRunner
from svip.seeds import check_seed
from svip.skills.node_parameters import skill_node_parameters
from svip.skills.registry import find_skills
from svip_msgs.action import RunSkill, WaitForSubgoal
from svip_policy.models import load_checkpoint, set_threads
from svip_ros import conversions as conv
from svip_ros.actions import LockedActionClient
from svip_ros.frames import CAMERA_FRAME, KnownFrames
from svip_ros.input_node import InputNode
from svip_ros.node import declare, guarded, run
from svip_ros.on_demand import OnDemand
from svip_ros.qos import COMMAND, RELIABLE, SENSOR


@dataclass
class Observations:
    """The latest proprioception and object clouds, shared between callbacks."""

    joints: np.ndarray | None = None
    clouds: dict[str, np.ndarray] | None = None
    joints_at: float | None = None  # monotonic time the latest joint state came
    joints_stamp: float | None = None  # the cell's clock (s) of the latest joint state
    cloud_stamp: float | None = None  # ... and of the latest cloud's frame

    def ready(self, objects: list[str]) -> bool:
        return (
            self.joints is not None and self.clouds is not None and set(objects) <= set(self.clouds)
        )


@dataclass
class StopFlags:
    subgoal: bool = False
    note: str = ""


def warm_up(runner: PolicyRunner, n_objects: int) -> None:
    """One chunk on a dummy observation, so that the first real action is not late (the first
    inference of a process is several times slower than the next ones)."""
    proprio = np.zeros(runner.policy.config.proprio_dim)
    clouds = [np.zeros((runner.policy.config.cloud_points, 3)) for _ in range(n_objects)]
    runner.step(proprio, clouds)
    runner.reset()


@dataclass
class LoadedSkill:
    """One skill this node runs: its policy's runner, the object clouds it takes (in order) and
    their labels, and the sub-goal the monitor is asked for (its observable effect)."""

    name: str
    runner: PolicyRunner
    objects: list[str]
    labels: dict[str, int]
    subgoal: str


class PolicyRunnerNode(Node):
    def __init__(self) -> None:
        super().__init__("policy_runner")
        # empty parameters ("", [""]) are the skill folder's (svip.skills.node_parameters)
        skill = declare(self, "skill", "insert", "the skill whose policy is run")
        more = [s for s in declare(self, "skills", [""], "several skills' policies") if s]
        models_dir = declare(self, "models_dir", "", "checkpoint folder")
        policy_objects = declare(self, "objects", [""], "policy's object clouds")
        subgoal = declare(self, "subgoal", "", "the skill's effect, for the monitor")
        file = declare(self, "policy", "policy.pt", "policy checkpoint")
        if more and (models_dir or any(policy_objects) or subgoal):
            raise ValueError(
                "skills: each skill runs from its own folder (models/, skill.yaml's objects, "
                "its effect); models_dir, objects and subgoal are for one skill alone"
            )
        self.rate_hz = float(declare(self, "rate_hz", 50.0, "action rate (Hz)"))
        self.default_timeout = float(declare(self, "default_timeout_s", 8.0, "deadline if 0"))
        self.max_timeout = float(declare(self, "max_timeout_s", 120.0, "longest deadline"))
        monitor_action = declare(self, "monitor_action", "wait_for_subgoal", "monitor's action")
        self.min_points = int(declare(self, "min_cloud_points", 10, "points for an object cloud"))
        self.feedback_period = float(declare(self, "feedback_period_s", 0.2, "feedback period"))
        self.clip_grippers = bool(declare(self, "clip_grippers", True, "grippers into [0, 1]"))
        self.max_joint_age = float(
            declare(self, "max_joint_age_s", 2.0, "joint_states silent this long: stop")
        )
        self.max_view_age = float(
            declare(self, "max_view_age_s", 0.18, "no action from an older view (cell s)")
        )
        self.max_wait = float(
            declare(self, "max_wait_s", 10.0, "wall s a run may wait for a step's inputs")
        )
        set_threads(int(declare(self, "threads", 1, "torch threads")))
        positive = (self.rate_hz, self.default_timeout, self.feedback_period, self.max_joint_age,
                    self.max_view_age)  # fmt: skip
        if not min(positive) > 0 or not self.max_wait >= 0:
            raise ValueError(
                "rate_hz, default_timeout_s, feedback_period_s, max_joint_age_s and "
                "max_view_age_s must be positive, max_wait_s not negative"
            )
        registry = find_skills()
        self.skills: dict[str, LoadedSkill] = {}
        for name in more or [skill]:
            own = not more  # one skill: the node's parameters may override its folder's
            params = skill_node_parameters(
                registry.get(name),
                models_dir=models_dir if own else "",
                policy_objects=policy_objects if own else [""],
                subgoal=subgoal if own else "",
            )
            self.skills[name] = self._load(name, params, file)
        self.labels = {n: lab for s in self.skills.values() for n, lab in s.labels.items()}
        self.obs = Observations()
        self.lock = threading.Lock()
        self.running = False

        self.pub_action = self.create_publisher(Float64MultiArray, "action", COMMAND)
        # the clouds on a node of their own (svip_ros.input_node: waking this node's executor
        # for each cost a fifth of a core idle; they take self.lock), each checked as it comes
        # (a cloud of an unknown frame is refused then); the 50 Hz joint states and the camera
        # pose are read when they are needed (svip_ros.on_demand), the newest then, so that an
        # idle runner is woken by neither
        self.on_demand = OnDemand(self)
        self.joint_states = self.on_demand.subscribe(JointState, "joint_states", RELIABLE)
        self._joints_in = guarded(self, "joint_states")(self.on_joints)
        # a cloud in the camera's optical frame is brought into the world by its pose; made
        # before the cloud subscription, whose node spins on its own and may deliver at once
        camera_frame = declare(self, "camera_frame", CAMERA_FRAME, "the camera's optical frame")
        self.frames = KnownFrames(self.on_demand, camera_frame)
        self.inputs = InputNode(self)
        sub = self.inputs.create_subscription
        sub(PointCloud2, "perception/points", guarded(self, "points")(self.on_points), SENSOR)
        clients = ReentrantCallbackGroup()
        self.monitor = LockedActionClient(
            self, WaitForSubgoal, monitor_action, callback_group=clients
        )
        self.server = ActionServer(
            self,
            RunSkill,
            "run_skill",
            execute_callback=self.execute,
            goal_callback=self.on_goal,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(),
        )

    def _load(self, name: str, params, file: str) -> LoadedSkill:
        objects = list(params.policy_objects)
        policy, path = load_checkpoint(str(params.models_dir), file, BimanualPolicy.kind)
        if policy.config.n_objects != len(objects):
            raise ValueError(
                f"{path}: the policy takes {policy.config.n_objects} object clouds, "
                f"objects lists {len(objects)}"
            )
        runner = PolicyRunner(policy)
        warm_up(runner, len(objects))
        registry = object_registry()
        labels = {o: registry.label_of(o) for o in objects}
        self.get_logger().info(
            f"policy runner for '{name}' ({path.name}, {policy.config.head} head), "
            f"{self.rate_hz:.0f} Hz, objects {objects}"
        )
        return LoadedSkill(name, runner, objects, labels, params.subgoal)

    def destroy_node(self) -> None:
        self.inputs.close()
        self.on_demand.close()
        super().destroy_node()

    # -- inputs -----------------------------------------------------------------------------
    def on_joints(self, msg: JointState, received: float) -> None:
        joints = conv.from_joint_state(msg, conv.JOINT_NAMES)
        with self.lock:
            self.obs.joints = joints
            self.obs.joints_at = received
            self.obs.joints_stamp = conv.from_stamp(msg.header.stamp)

    def read_joints(self) -> None:
        """The joint states come since the last read (the newest is kept)."""
        for taken in self.joint_states.take():
            self._joints_in(taken.msg, taken.received)

    def on_points(self, msg: PointCloud2) -> None:
        points, labels = conv.from_cloud(msg, "perception/points")
        if labels is None:
            raise ValueError("perception/points has no 'label' field")
        points = self.frames.to_world(msg.header, points, "perception/points")
        seen = {}
        for name, label in self.labels.items():
            mask = labels == label
            if np.count_nonzero(mask) >= self.min_points:
                seen[name] = points[mask]
        with self.lock:
            self.obs.clouds = {**(self.obs.clouds or {}), **seen}
            self.obs.cloud_stamp = conv.from_stamp(msg.header.stamp)

    def joints_silence(self, now: float) -> float | None:
        """Seconds since the latest joint state when more than max_joint_age_s, else None."""
        self.read_joints()
        with self.lock:
            at = self.obs.joints_at
        return None if at is None or now - at <= self.max_joint_age else now - at

    def observation(self, objects: list[str]) -> tuple[np.ndarray, list[np.ndarray]] | None:
        self.read_joints()
        with self.lock:
            if not self.obs.ready(objects):
                return None
            return self.obs.joints.copy(), [self.obs.clouds[n] for n in objects]

    def joints_stamp(self) -> float | None:
        with self.lock:
            return self.obs.joints_stamp

    def not_ready(self, last: float | None) -> str:
        """Why this control step's inputs are not there yet ("": they are): no joint state
        newer than `last` (the stamp the last action was computed from), or a view older than
        max_view_age_s behind the newest joint state."""
        with self.lock:
            joints, cloud = self.obs.joints_stamp, self.obs.cloud_stamp
        if joints is None:
            return ""
        if last is not None and joints <= last:
            return "joint state"
        if cloud is not None and joints - cloud > self.max_view_age:
            return "view"
        return ""

    # -- the action -------------------------------------------------------------------------
    def on_goal(self, _request) -> GoalResponse:
        with self.lock:
            if self.running:
                self.get_logger().warning("run_skill refused: a skill is already running")
                return GoalResponse.REJECT
            self.running = True
        return GoalResponse.ACCEPT

    def skill_of(self, goal) -> LoadedSkill:
        if goal.skill not in self.skills:
            have = ", ".join(f"'{s}'" for s in self.skills)
            raise ValueError(f"unknown skill '{goal.skill}'; this runner has {have}")
        return self.skills[goal.skill]

    def timeout_of(self, goal) -> float:
        self.skill_of(goal)
        t = float(goal.timeout_s)
        if not math.isfinite(t) or t < 0 or t > self.max_timeout:
            raise ValueError(f"timeout_s must be in [0, {self.max_timeout}], got {t}")
        return self.default_timeout if t == 0 else t

    def execute(self, goal_handle) -> RunSkill.Result:
        started = time.monotonic()
        try:
            return self._execute(goal_handle, started)
        except ValueError as exc:
            self.get_logger().warning(f"run_skill: bad request: {exc}")
            return self._finish(goal_handle, started, 0, "error", f"bad request: {exc}")
        except Exception as exc:  # a bug must not take the node down
            self.get_logger().error(f"run_skill: internal error: {type(exc).__name__}: {exc}")
            return self._finish(goal_handle, started, 0, "error", f"internal error: {exc}")
        finally:
            with self.lock:
                self.running = False

    def _execute(self, goal_handle, started: float) -> RunSkill.Result:
        goal = goal_handle.request
        deadline = started + self.timeout_of(goal)
        skill = self.skill_of(goal)
        skill.runner.reset(check_seed(goal.seed))
        flags = StopFlags()
        # the monitor watches for as long as the run may last (its deadline moved by waits)
        longest = deadline - time.monotonic() + self.max_wait
        monitor_goal = self._ask_monitor(skill.subgoal, longest, flags)
        try:
            return self._stream(goal_handle, skill, started, deadline, flags)
        finally:
            if monitor_goal is not None and monitor_goal.done():
                handle = monitor_goal.result()
                if handle is not None and handle.accepted:
                    handle.cancel_goal_async()

    def _stream(
        self, goal_handle, skill: LoadedSkill, started: float, deadline: float, flags: StopFlags
    ):
        period, steps, next_tick = 1.0 / self.rate_hz, 0, time.monotonic()
        next_feedback = started + self.feedback_period
        waited, waiting, last = 0.0, "", time.monotonic()  # waiting: for what ("": not)
        waits = {"joint state": 0, "view": 0}  # waits begun, by what they waited for
        used = None  # the stamp of the joint state the last action was computed from
        while True:
            now = time.monotonic()
            if waiting:  # the deadline moves on by the wait, up to max_wait_s in a run
                grown = min(now - last, self.max_wait - waited)
                waited, deadline = waited + grown, deadline + grown
            last = now
            if goal_handle.is_cancel_requested:
                return self._finish(goal_handle, started, steps, "canceled", "canceled")
            if flags.subgoal:
                return self._finish(
                    goal_handle, started, steps, "subgoal", flags.note, waited, waits
                )
            if now >= deadline:
                unseen = "" if steps else " (no observations: joint_states and object clouds)"
                text = f"deadline passed after {now - started:.2f} s, {steps} actions{unseen}"
                return self._finish(goal_handle, started, steps, "deadline", text, waited, waits)
            silent = self.joints_silence(now)
            if silent is not None:
                text = (
                    f"joint_states silent for {silent:.1f} s (the bridge lost?): stopped after "
                    f"{steps} actions, the arms hold their last command"
                )
                return self._finish(goal_handle, started, steps, "error", text)
            obs = self.observation(skill.objects)
            missing = self.not_ready(used) if obs is not None else ""
            if missing and waited < self.max_wait:
                waits[missing] += 0 if waiting == missing else 1
                waiting = missing
            elif obs is not None:
                waiting = ""
                used = self.joints_stamp()
                action = skill.runner.step(*obs)
                if self.clip_grippers:
                    action[GRIPPERS] = np.clip(action[GRIPPERS], 0.0, 1.0)
                self.pub_action.publish(Float64MultiArray(data=action.tolist()))
                steps += 1
            now = time.monotonic()
            if now >= next_feedback:
                goal_handle.publish_feedback(
                    RunSkill.Feedback(steps=steps, elapsed_s=now - started)
                )
                next_feedback = max(next_feedback + self.feedback_period, now)
            if waiting:  # looked for again soon: the step's inputs may come any moment
                wake = time.monotonic() + period / 10
            else:
                next_tick = max(next_tick + period, time.monotonic())  # late: do not catch up
                wake = next_tick
            time.sleep(max(0.0, min(wake, deadline) - time.monotonic()))

    def _ask_monitor(self, subgoal: str, timeout: float, flags: StopFlags):
        if not subgoal:
            return None
        if not self.monitor.server_is_ready():
            self.get_logger().warning("scene graph monitor not available: sub-goal not watched")
            return None
        request = WaitForSubgoal.Goal(condition=subgoal, timeout_s=max(0.0, timeout))
        sent = self.monitor.send_goal_async(request)

        def on_result(future) -> None:
            result = future.result().result
            if result.success:
                flags.note = f"sub-goal {subgoal} holds"
                flags.subgoal = True
            elif not result.timed_out:
                self.get_logger().warning(f"monitor: {result.message}")

        def on_accepted(future) -> None:
            handle = future.result()
            if handle is None or not handle.accepted:
                self.get_logger().warning(f"monitor refused the sub-goal {subgoal}")
                return
            handle.get_result_async().add_done_callback(on_result)

        sent.add_done_callback(on_accepted)
        return sent

    def _finish(
        self,
        goal_handle,
        started: float,
        steps: int,
        reason: str,
        text: str,
        waited: float = 0.0,
        waits: dict[str, int] | None = None,
    ):
        if waits and any(waits.values()):
            text += (
                f"; waited {waited:.1f} s for this step's inputs ("
                + ", ".join(f"a {what} {n} times" for what, n in waits.items() if n)
                + ")"
            )
        result = RunSkill.Result(
            success=reason == "subgoal",
            timed_out=reason == "deadline",
            message=text,
            reason=reason,
            steps=steps,
            elapsed_s=time.monotonic() - started,
        )
        if reason == "canceled":
            goal_handle.canceled()
        elif result.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        self.get_logger().info(f"run_skill: {reason}: {text}")
        return result


def main() -> int:
    return run(PolicyRunnerNode, threads=4)


if __name__ == "__main__":
    raise SystemExit(main())
