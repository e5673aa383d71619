"""RosCell: the executive's CellInterface (svip.execution.cell) over the node graph.

- observe: the perception node's labelled cloud and detected objects of one camera frame
  (perception/points + perception/objects, paired by stamp) and the bridge's joint_states,
  no older than the bridge's simulated time when asked (get_cell_status) minus one camera
  period (a lock-stepped bridge renders only while it steps);
- run_trajectory: one trajectory_msgs/JointTrajectory on {arm}/joint_trajectory, then waits
  until the bridge has run it and the arm has settled (get_cell_status: control steps and busy
  arms; the bridge's `command` tells that it received the trajectory); a trajectory the
  bridge rejects (sim_bridge/rejected) is a failed step (StepFailed: nothing moved, the
  executive replans; the in-process cell raises ValueError instead);
- run_policy: the policy runner's run_skill action for the skill (a RemoteSkill names it); the
  runner stops once the scene graph monitor reports the skill's effect seen; after the
  runner's deadline the monitor gets `effect_grace_s` more to report it (perception lags);
- wait_subgoal: the scene graph monitor's wait_for_subgoal action (does a step's observable
  effect hold in Gr(s_t) as the monitor builds it from perception?).

Messages from before a reset of the cell are dropped: a reset is seen in get_cell_status (another
setup or seed, or the step counter going back) and in joint_states (time going backwards).
While an execution holds the episode (`hold_episode`), a new one ends it instead (CellLost:
the cell was reset under the plan, or its bridge died and came back in a state of its own).

Peers that die: every wait has a wall-clock deadline and ends early when `cancelled()` says
so or the node shuts down (SIGINT, SIGTERM). What is decided is from what the graph shows, never
from the simulator: a get_cell_status request or an action goal that is not answered within its
attempt time is sent again (one sent to a server that has just restarted may reach its dead
predecessor only), up to the service timeout; an action server that sends no feedback for
`peer_silence_s` while it runs a goal is lost (the policy runner sends it every 0.2 s, the
monitor every 0.5 s). A skill whose policy runner was lost goes on once the runner is back
(`skill_resumes`); a runner or monitor lost beyond that fails the step (PeerLost, a StepFailed:
nothing moves while the executive replans from the scene as then perceived, by which time the
launcher has restarted it); a lost bridge ends the execution (CellLost), unless it comes back
within the service timeout with the episode's state (the sim bridge restores what it saved:
its episode token then reads `<token>+<n>`, the n-th restoration of the episode `<token>`).
Then the plan goes on: the perceived state of before is forgotten, and a trajectory that was
running when it died, which died with it, fails its step (BridgeRestarted, a StepFailed: the
executive replans from the scene as then perceived); a step that had nothing in flight on the
bridge is not disturbed.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg

from svip.action_layout import ACTION_SIZE, ARM_BLOCK
from svip.control import JointTrajectory
from svip.execution.cell import hold_trajectories
from svip.execution.executive import StepFailed
from svip.execution.remote import TrajectoryWatch, trajectory_steps
from svip.perception.clouds import Perception
from svip.planning.scene import PlanningScene
from svip_msgs.action import RunSkill, WaitForSubgoal
from svip_msgs.msg import DetectedObjects
from svip_msgs.srv import GetCellStatus
from svip_ros import conversions as conv
from svip_ros.actions import LockedActionClient
from svip_ros.cell_topics import episode_token
from svip_ros.input_node import InputNode
from svip_ros.on_demand import OnDemand
from svip_ros.qos import COMMAND, RELIABLE, SENSOR

EPS = 1e-6


class CellError(RuntimeError):
    """The node graph did not do what was asked in time (a node missing, a reply lost)."""


class Cancelled(CellError):
    """The caller asked to stop, or the node is shutting down."""


class CellLost(CellError):
    """The bridge stopped answering, or came back (restarted, or the cell reset) in another
    episode than the one the execution holds: the plan's cell is gone."""


class PeerLost(StepFailed, CellError):
    """A node the step needs (the policy runner, the scene graph monitor) stopped answering or
    went silent mid-goal: the step failed; nothing moved since."""


class BridgeRestarted(StepFailed, CellError):
    """The bridge died while a trajectory ran and came back with the cell's state: the
    trajectory died with it, the arms hold where the restored cell has them."""


class TrajectoryRejected(StepFailed):
    """The bridge refused a trajectory (out of range, too fast, a jump from its command):
    nothing moved."""


@dataclass(frozen=True)
class RosCellSettings:
    control_dt: float = 0.02
    camera_period_s: float = 0.1
    observe_timeout_s: float = 20.0
    service_timeout_s: float = 20.0
    trajectory_timeout_s: float = 60.0  # wall seconds beyond the trajectory's own duration
    policy_timeout_scale: float = 1.0  # the runner's wall deadline = executive's timeout x this
    # After a skill's deadline the monitor is asked once more, for this long, whether its effect
    # holds: perception and the monitor lag the cell (more on a loaded host), so an effect
    # reached just before the deadline is reported just after it.
    effect_grace_s: float = 2.0
    hold_retry_s: float = 0.2  # a refused hold is made again this long after (see `hold`)
    # a hold after a skill waits this long at most for the bridge to have stepped every action
    # the policy runner sent (see `hold`); past it the hold is made from what was heard
    actions_timeout_s: float = 10.0
    poll_s: float = 0.01
    # a get_cell_status request / an action goal unanswered this long is sent again
    status_attempt_s: float = 3.0
    accept_timeout_s: float = 5.0
    peer_silence_s: float = 5.0  # an action server with no feedback this long (running) is lost
    peer_return_s: float = 30.0  # wait this long for a lost action server to be back (restarted)
    skill_resumes: int = 1  # a learned skill whose runner was lost goes on this often (run_policy)
    reset_settle_s: float = 0.5  # frames received this soon after a reset is seen are dropped
    # The first observation of an episode takes a frame received after first_frames frames
    # of it, and waits up to first_extra_frames frames more while an object its setup places
    # (`expected`) is not in it; perception fuses every frame since the episode began. The
    # realistic segmenter loses the 4 px peg in a third of the frames: planned from the first
    # frame alone, a third of the graph's trials had no peg and no plan (the planner node
    # gives perception.yaml's evidence.first_frames and first_extra_frames, the in-process
    # cell's).
    first_frames: int = 5
    first_extra_frames: int = 10
    min_points: int = 8
    status_service: str = "get_cell_status"
    run_skill_action: str = "run_skill"
    subgoal_action: str = "wait_for_subgoal"
    rejected_topic: str = "sim_bridge/rejected"
    velocity_limits: tuple[float, ...] = ()  # an arm's joints (6), for bringing commands back


class RosCell:
    def __init__(
        self,
        node: Node,
        settings: RosCellSettings,
        expected: Callable[[str], tuple[str, ...]] = lambda setup: (),
    ) -> None:
        """`expected(setup)`: the objects a setup (GetCellStatus.setup) places, what an operator
        knows is on the table, not where (none for a setup it does not know)."""
        self.node = node
        self.s = settings
        self.expected = expected
        self.lock = threading.Lock()
        self.joints: tuple[float, np.ndarray] | None = None
        self.frames: dict[int, dict[str, object]] = {}  # stamp (ns) -> points / objects msgs
        self.rejected: list[str] = []
        self.episode: tuple | None = None  # (setup, seed, control steps, time, token) last reported
        self.accept_after = 0.0  # wall time before which frames are dropped (after a reset)
        self.frames_taken = 0  # frames (their objects) accepted since the episode began
        self.first_observed = False  # the episode's first observation was made
        self.cancelled: Callable[[], bool] = lambda: False
        self.held_episode: tuple | None = None  # (setup, seed) an execution runs in
        self.bridge_restarts = 0  # bridges seen back with the episode's state (restored)
        group = ReentrantCallbackGroup()
        # the camera-rate frames on a node of their own (svip_ros.input_node: waking the
        # planner's executor for each cost a fifth of a core idle); their callbacks take
        # self.lock. The 50 Hz joint states and commands are read when they are asked for
        # (svip_ros.on_demand, `_read`: the newest then), so that they wake nothing idle.
        self.on_demand = OnDemand(node)
        self._read_lock = threading.Lock()  # taken before self.lock, never inside it
        self.joint_states = self.on_demand.subscribe(JointState, "joint_states", RELIABLE)
        self.commands = self.on_demand.subscribe(Float64MultiArray, "command", RELIABLE)
        self.inputs = InputNode(node)
        sub = self.inputs.create_subscription
        sub(PointCloud2, "perception/points", lambda m: self._on_frame("points", m), SENSOR)
        sub(DetectedObjects, "perception/objects", lambda m: self._on_frame("objects", m),
            RELIABLE)  # fmt: skip
        sub(String, settings.rejected_topic, self._on_rejected, RELIABLE)
        self.command: np.ndarray | None = None  # the bridge's last applied command (14)
        self.trajectory_pubs = {
            arm: node.create_publisher(JointTrajectoryMsg, f"{arm}/joint_trajectory", COMMAND)
            for arm in ("left", "right")
        }
        self.status_client = node.create_client(
            GetCellStatus, settings.status_service, callback_group=group
        )
        self.skill_client = LockedActionClient(
            node, RunSkill, settings.run_skill_action, callback_group=group
        )
        self.subgoal_client = LockedActionClient(
            node, WaitForSubgoal, settings.subgoal_action, callback_group=group
        )

    # -- inputs -----------------------------------------------------------------------------
    def _on_joints(self, msg: JointState) -> None:
        try:
            q = conv.from_joint_state(msg, conv.JOINT_NAMES)
        except ValueError as exc:
            self.node.get_logger().error(f"joint_states rejected: {exc}")
            return
        stamp = conv.from_stamp(msg.header.stamp)
        with self.lock:
            if self.joints is not None and stamp < self.joints[0] - EPS:
                self.frames.clear()  # the cell was reset: older frames are of another episode
            self.joints = (stamp, q)

    def _read(self) -> None:
        """The joint states and commands come since the last read, in order (the newest of
        each is kept). Called before self.joints or self.command is looked at, outside
        self.lock (the handlers take it). One read at a time: two threads' reads handled
        interleaved could apply an older joint state after a newer one, which reads as a reset
        (the frames would be cleared)."""
        with self._read_lock:
            for taken in self.joint_states.take():
                self._on_joints(taken.msg)
            for taken in self.commands.take():
                self._on_command(taken.msg)

    def _on_frame(self, part: str, msg) -> None:
        self._read()  # a frame newer than the cell's time is from before a reset
        try:
            conv.check_frame(msg.header, "world", f"perception/{part}")
        except ValueError as exc:
            self.node.get_logger().error(f"{exc}: rejected")
            return
        ns = conv.stamp_ns(msg.header.stamp)
        with self.lock:
            if time.monotonic() < self.accept_after:
                return  # perhaps still of the episode before a reset
            if self.joints is not None and ns * 1e-9 > self.joints[0] + EPS:
                return  # newer than the cell's time: from before a reset
            self.frames.setdefault(ns, {})[part] = msg
            self.frames_taken += part == "objects"
            for old in sorted(self.frames)[:-12]:
                del self.frames[old]

    def _on_command(self, msg: Float64MultiArray) -> None:
        if len(msg.data) == len(conv.JOINT_NAMES):
            with self.lock:
                self.command = np.asarray(msg.data, dtype=np.float64)

    def _on_rejected(self, msg: String) -> None:
        with self.lock:
            self.rejected.append(msg.data)

    # -- waiting ----------------------------------------------------------------------------
    def _until(self, ready: Callable[[], object], timeout: float, what: str):
        """ready()'s first truthy value within `timeout` s, else None; Cancelled when the caller
        cancels or the node shuts down (its executor stops: nothing would answer)."""
        deadline = time.monotonic() + timeout
        while True:
            if self.cancelled():
                raise Cancelled(f"cancelled while waiting for {what}")
            if not self.node.context.ok():
                raise Cancelled(f"the planner is shutting down (while waiting for {what})")
            value = ready()
            if value is not None and value is not False:
                return value
            if time.monotonic() > deadline:
                return None
            time.sleep(self.s.poll_s)

    def _wait(self, ready: Callable[[], object], timeout: float, what: str):
        value = self._until(ready, timeout, what)
        if value is None:
            raise CellError(f"no {what} within {timeout:.0f} s")
        return value

    def _attempts(self, budget_s: float, lost: Callable[[], Exception]) -> Iterator[float]:
        """The seconds left of `budget_s` before each attempt; `lost()` is raised once none are
        left. Each attempt waits for its server first (a lost one is not there to send to)."""
        started = time.monotonic()
        while (left := budget_s - (time.monotonic() - started)) > 0:
            yield left
        raise lost()

    def status(self) -> GetCellStatus.Response:
        """The bridge's status; each request unanswered for status_attempt_s is sent again, up
        to service_timeout_s (CellLost after that: the bridge is gone)."""
        name, budget = self.s.status_service, self.s.service_timeout_s
        unanswered = 0

        def lost() -> CellLost:
            return CellLost(f"the bridge is lost: {name} unanswered for {budget:.0f} s")

        for left in self._attempts(budget, lost):
            if self._until(self.status_client.service_is_ready, left, f"service {name}") is None:
                continue
            future = self.status_client.call_async(GetCellStatus.Request())
            attempt = min(self.s.status_attempt_s, max(left, self.s.poll_s))
            if self._until(future.done, attempt, f"reply from {name}") is None:
                self.status_client.remove_pending_request(future)
                unanswered += 1
                continue
            reply = future.result()
            if reply is None or not reply.success:
                raise CellError(f"{name} failed: {getattr(reply, 'message', '')}")
            self._check_episode(reply, unanswered)
            return reply
        raise AssertionError("unreachable: _attempts raises when the time is up")

    def hold_episode(self, hold: bool = True) -> None:
        """From now on (hold) a new episode of the cell ends the execution (CellLost) instead of
        being followed; the episode held is the last one seen."""
        with self.lock:
            self.held_episode = self.episode[:2] if hold and self.episode else None

    def _check_episode(self, reply: GetCellStatus.Response, unanswered: int = 0) -> None:
        """A new episode (the first status, another setup, seed or episode token, the step
        counter or the time going back): forget what was perceived; frames in flight are dropped for
        `reset_settle_s` (a reset keeps the time stamps of the episode before, 0). Under a
        held episode it is CellLost."""
        now = (
            reply.setup,
            int(reply.seed),
            int(reply.control_steps),
            float(reply.time),
            reply.episode,
        )
        with self.lock:
            last, self.episode = self.episode, now
            # the same episode: its token (a bridge restarted in the same setup and seed at step
            # 0, before the plan's first step had moved the clock, looked like it without one)
            # and a clock that did not go back
            if (
                last is not None
                and (last[0], last[1], last[4]) == (now[0], now[1], now[4])
                and now[2] >= last[2]
                and now[3] >= last[3]
            ):
                return
            self.frames.clear()
            self.joints = None
            self.accept_after = time.monotonic() + self.s.reset_settle_s
            self.frames_taken = 0
            held = self.held_episode
            restored = (
                last is not None
                and (last[0], last[1]) == (now[0], now[1])
                and episode_token(last[4])[0] == episode_token(now[4])[0]
                and episode_token(now[4])[1] > episode_token(last[4])[1]
            )
            if restored:
                self.bridge_restarts += 1
            else:
                self.first_observed = False
        if restored:  # the same episode, its state kept: the plan goes on (see the docstring)
            self.node.get_logger().warning(
                f"the bridge came back with the episode's state (restoration "
                f"{episode_token(now[4])[1]}, t={now[3]:.2f} s, {unanswered} "
                f"{self.s.status_service} requests unanswered): what was perceived is forgotten"
            )
            return
        self.node.get_logger().info(f"new episode: {now[0]} seed {now[1]}, t={now[3]:.2f} s")
        if held is not None:
            where = f"setup {now[0]} seed {now[1]} at t={now[3]:.2f} s"
            if unanswered:
                raise CellLost(
                    f"the bridge was lost ({unanswered} {self.s.status_service} requests "
                    f"unanswered) and came back in a new episode ({where}): the plan's cell "
                    "state is gone"
                )
            raise CellLost(
                f"the cell's episode changed under the plan (now {where}: reset, or its bridge "
                f"restarted): held {held[0]} seed {held[1]}"
            )

    def _joints_at(self, t_ref: float, asked: float) -> tuple[float, np.ndarray] | None:
        """The latest joint state if it is of the cell's time t_ref (read at wall time
        `asked`) or later, and not from before a reset."""
        self._read()
        with self.lock:
            joints = self.joints
        if joints is None:
            return None
        slack = 2.0 * (time.monotonic() - asked) + 0.5  # a realtime bridge keeps stepping
        return joints if t_ref - EPS <= joints[0] <= t_ref + slack else None

    def _latest(self, floor: float) -> float:
        self._read()
        with self.lock:
            return max(floor, self.joints[0] if self.joints is not None else floor)

    def _frame_since(self, earliest: float, latest: float) -> tuple[object, object] | None:
        with self.lock:
            for ns in sorted(self.frames, reverse=True):
                parts = self.frames[ns]
                if earliest - EPS <= ns * 1e-9 <= latest + EPS and len(parts) == 2:
                    return parts["points"], parts["objects"]
        return None

    # -- CellInterface ----------------------------------------------------------------------
    def observe(self) -> tuple[PlanningScene, Perception]:
        asked = time.monotonic()
        t_ref = self.status().time
        t_joints, q = self._wait(
            lambda: self._joints_at(t_ref, asked), self.s.observe_timeout_s, "joint state"
        )
        what = f"perception frame of t={t_ref:.2f} s (perception/points + perception/objects)"
        with self.lock:
            first, setup = not self.first_observed, self.episode[0] if self.episode else ""
        if first:
            self._wait(
                lambda: self.frames_taken >= self.s.first_frames, self.s.observe_timeout_s, what
            )
        points, objects = self._wait(
            lambda: self._frame_since(t_ref - self.s.camera_period_s, self._latest(t_joints)),
            self.s.observe_timeout_s,
            what,
        )
        seen = conv.perception(points, objects, self.s.min_points)
        if first:
            seen = self._first_frames(seen, setup)
        with self.lock:
            self.first_observed = True
        return PlanningScene.from_perception(seen, q, self.s.min_points), seen

    def _first_frames(self, seen: Perception, setup: str) -> Perception:
        """The episode's first observation: newer frames, up to first_extra_frames of them,
        while an object the setup places is not seen (the first frame that has them all, or
        the last one; an object seen in none is left out of the scene, said in the log)."""
        expected = self.expected(setup)
        unseen = [n for n in expected if seen.object_centres.get(n) is None]
        with self.lock:
            last = self.frames_taken
        limit = self.s.first_frames + self.s.first_extra_frames
        while unseen and last < limit:
            more = self._until(
                lambda n=last: self.frames_taken > n, self.s.observe_timeout_s, "another frame"
            )
            if more is None:
                break
            with self.lock:
                last = self.frames_taken
            frame = self._frame_since(-math.inf, math.inf)  # the newest whole frame
            if frame is None:
                continue
            seen = conv.perception(*frame, self.s.min_points)
            unseen = [n for n in expected if seen.object_centres.get(n) is None]
        if unseen:
            self.node.get_logger().warning(
                f"first observation of {setup}: {', '.join(unseen)} not seen in {last} frames"
            )
        return seen

    def joint_positions(self) -> np.ndarray:
        asked = time.monotonic()
        t_ref = self.status().time
        _, q = self._wait(
            lambda: self._joints_at(t_ref, asked), self.s.observe_timeout_s, "joint state"
        )
        return q.copy()

    def run_trajectory(self, arm: str, trajectory: JointTrajectory) -> None:
        self.run_trajectories({arm: trajectory})

    def run_trajectories(self, trajectories) -> None:
        """Each arm's trajectory sent at once (both arms carrying a joined pair: the bridge
        starts each as it arrives, a control step or two apart), each watched to its end as
        one alone is."""
        start = self.status()  # one status: the trajectories are sent back to back
        pending = {arm: self._send_trajectory(arm, t, start) for arm, t in trajectories.items()}
        longest = max(t.duration for t in trajectories.values())

        def done() -> bool:
            for arm in [a for a, ended in pending.items() if ended()]:
                del pending[arm]
            return not pending

        timeout = self.s.trajectory_timeout_s + 2.0 * longest
        arms = " and ".join(trajectories)
        self._wait(done, timeout, f"end of the {arms} trajectory ({longest:.1f} s)")

    def _send_trajectory(
        self, arm: str, trajectory: JointTrajectory, start: GetCellStatus.Response
    ) -> Callable[[], bool]:
        """Publish `arm`'s trajectory (`start`: the bridge's status just before); returns
        whether it has ended (raising when the bridge rejected it or died meanwhile)."""
        if arm not in self.trajectory_pubs:
            raise ValueError(f"arm must be 'left' or 'right', got {arm!r}")
        restarts = self.bridge_restarts  # a bridge back before it was sent: it runs there
        final = trajectory.positions[-1]
        watch = TrajectoryWatch(
            arm,
            int(start.control_steps),
            trajectory_steps(trajectory.duration, self.s.control_dt),
            final,
        )
        layout = np.arange(ACTION_SIZE)[ARM_BLOCK[arm]][: len(final)]  # joints, gripper
        with self.lock:
            seen_rejections = len(self.rejected)
        self.trajectory_pubs[arm].publish(conv.joint_trajectory(arm, trajectory))

        def done() -> bool:
            with self.lock:
                new = [r for r in self.rejected[seen_rejections:] if r.startswith(arm)]
            if new:  # nothing moved: a failed step (the executive replans)
                raise TrajectoryRejected(f"the bridge rejected the trajectory: {new[0]}")
            status = self.status()
            if self.bridge_restarts != restarts:
                raise BridgeRestarted(
                    f"the bridge died during the {arm} trajectory and came back with the cell's "
                    f"state at t={status.time:.2f} s: the trajectory died with it"
                )
            self._read()
            with self.lock:
                command = None if self.command is None else self.command[layout]
            return watch.update(int(status.control_steps), list(status.busy_arms), command)

        return done

    def run_policy(
        self,
        policy,
        objects: tuple[str, ...],
        timeout_s: float,
        seed: int,
        effect=None,
        account=None,
    ) -> bool:
        """True when the runner saw the skill's effect (its sub-goal, reported by the scene
        graph monitor, which watches `effect` as its skill folder declares it, on its own held
        account; `account`, this process's, is not used)."""
        skill = getattr(policy, "name", None)
        if not skill:
            raise ValueError("run_policy: the policy must name the skill (a RemoteSkill)")
        deadline = float(timeout_s) * self.s.policy_timeout_scale
        goal = RunSkill.Goal(skill=skill, timeout_s=deadline, seed=int(seed))
        # A runner lost mid-skill left the arms holding its last command (nothing streams);
        # the policy closes the loop on what it observes, so once the runner is back the skill
        # goes on from where the cell is (the planner's grasp and switching-condition streams
        # plan nothing from the middle of a skill: a replan from there found no plan)
        for resume in range(self.s.skill_resumes + 1):
            try:
                before = int(self.status().control_steps)
                outcome = self._run_action(
                    self.skill_client, self.s.run_skill_action, goal, deadline, f"the {skill} skill"
                )
                break
            except PeerLost as exc:
                if resume == self.s.skill_resumes:
                    raise
                self.node.get_logger().warning(f"{exc}: the skill goes on once it is back")
        self.node.get_logger().info(f"run_skill {skill}: {outcome.reason}: {outcome.message}")
        if outcome.reason == "error":
            raise CellError(f"policy runner: {outcome.message}")
        self.hold(steps=before + int(outcome.steps))
        if outcome.success:
            return True
        if outcome.reason == "deadline" and self.s.effect_grace_s > 0:
            seen, message = self.wait_subgoal(f"(DoneBiOp {skill})", self.s.effect_grace_s)
            self.node.get_logger().info(
                f"run_skill {skill}: effect {'seen' if seen else 'not seen'} within "
                f"{self.s.effect_grace_s:.1f} s after the deadline ({message})"
            )
            return seen
        return False

    def hold(self, tolerance: float = 1e-3, attempts: int = 3, steps: int | None = None) -> None:
        """After a policy (or a contact that held an arm back): the bridge's command brought
        onto the measured joints of arms more than `tolerance` rad off, so that the next
        trajectory (which starts at the measured joints) is not refused as a jump.

        The hold starts at the command this node last heard the bridge apply, so it is made
        once the bridge has taken every action the policy sent: its control steps at `steps`
        or more (the count before the skill plus the runner's actions; a lock-stepped bridge
        steps once per action it receives, a realtime one is there at once), waited for up to
        actions_timeout_s. Why: a lock-stepped bridge may still be stepping the runner's
        queued actions when the runner reports its deadline, so a command heard before then is
        behind the bridge's and a hold from it is refused as a jump, and an action taken after
        a hold clears the hold's trajectory (svip.control.mux; docs/decisions.md, "A lifted
        object is not stood in for by where it rested; a hold starts after the last action").
        A hold refused all the same (an action heard late) is made again from the command
        heard by then, up to `attempts` times (a refusal moved nothing)."""
        if steps is not None:
            self._await_steps(steps)
        for attempt in range(attempts):
            q = self.joint_positions()
            self._read()
            with self.lock:
                command = None if self.command is None else self.command.copy()
            if command is None:
                return
            try:
                for arm, trajectory in hold_trajectories(
                    command, q, self.s.velocity_limits, tolerance=tolerance
                ):
                    self.run_trajectory(arm, trajectory)
                return
            except TrajectoryRejected as exc:
                if attempt + 1 == attempts:
                    raise
                self.node.get_logger().warning(f"hold: {exc}; again from the newer command")
                time.sleep(self.s.hold_retry_s)

    def _await_steps(self, steps: int) -> None:
        """Until the bridge's control steps reach `steps` (asked every 50 ms: each ask is a
        request the stepping bridge serves between its steps), or actions_timeout_s (said in
        the log: an action the bridge refused never steps)."""
        asked = [0.0, 0]  # when last asked, the steps then

        def reached() -> bool | None:
            if time.monotonic() - asked[0] < 0.05:
                return None
            asked[:] = [time.monotonic(), int(self.status().control_steps)]
            return True if asked[1] >= steps else None

        if self._until(reached, self.s.actions_timeout_s, "the policy's actions") is None:
            self.node.get_logger().warning(
                f"hold: the bridge at step {asked[1]}, not {steps}, after "
                f"{self.s.actions_timeout_s:.0f} s: holding from the command heard"
            )

    def wait_subgoal(self, condition: str, timeout_s: float) -> tuple[bool, str]:
        """Whether `condition` (PDDL literals over Pr(G)) holds in the monitor's scene graph
        within `timeout_s` wall seconds, and the monitor's message."""
        goal = WaitForSubgoal.Goal(condition=condition, timeout_s=float(timeout_s))
        outcome = self._run_action(
            self.subgoal_client, self.s.subgoal_action, goal, timeout_s, f"sub-goal {condition}"
        )
        if not outcome.success and not outcome.timed_out:  # a bad request, not a failed step
            raise CellError(f"monitor: {outcome.message}")
        return bool(outcome.success), outcome.message

    def _run_action(
        self, client: LockedActionClient, name: str, goal, deadline_s: float, what: str
    ):
        """Send `goal` (`_send`), wait for its result (its own deadline plus the service
        timeout) while the server keeps sending feedback, and cancel it when the wait ends
        any other way (the caller cancels, the server went silent, the node shuts down); the
        action's result message."""
        heard = [time.monotonic()]

        def on_feedback(_msg) -> None:
            heard[0] = time.monotonic()

        handle = self._send(client, name, goal, what, on_feedback)
        heard[0] = time.monotonic()
        result = handle.get_result_async()

        def done() -> bool:
            if result.done():
                return True
            silent = time.monotonic() - heard[0]
            if silent > self.s.peer_silence_s:
                raise PeerLost(
                    f"{name} is lost: no feedback for {silent:.1f} s while running {what}"
                )
            return False

        try:
            self._wait(done, deadline_s + self.s.service_timeout_s, f"result of {what}")
        except BaseException:
            with contextlib.suppress(Exception):  # a node shutting down cannot send it
                handle.cancel_goal_async()
            raise
        return result.result().result

    def _send(self, client: LockedActionClient, name: str, goal, what: str, on_feedback):
        """The goal's accepted handle. A goal unanswered for accept_timeout_s is sent again
        (and cancelled should its answer come late) while the server comes back, up to
        peer_return_s (PeerLost: its node is gone); a goal refused is a CellError, unless an
        earlier attempt may still hold the server (refused as busy: tried again)."""
        attempts = 0

        def lost() -> PeerLost:
            return PeerLost(
                f"{name} is lost: no server answered {what} within "
                f"{self.s.peer_return_s:.0f} s ({attempts} goals sent)"
            )

        for left in self._attempts(self.s.peer_return_s, lost):
            if self._until(client.server_is_ready, left, f"action {name}") is None:
                continue
            attempts += 1
            sent = client.send_goal_async(goal, feedback_callback=on_feedback)
            timeout = min(self.s.accept_timeout_s, max(left, self.s.poll_s))
            if self._until(sent.done, timeout, f"{what} accepted") is None:
                sent.add_done_callback(_cancel_if_accepted)
                self.node.get_logger().warning(
                    f"{name}: {what} not accepted within {timeout:.1f} s: sending it again"
                )
                continue
            handle = sent.result()
            if handle is not None and handle.accepted:
                return handle
            if attempts == 1:
                raise CellError(f"{what} was refused by {name}")
            time.sleep(self.s.accept_timeout_s / 10)  # an abandoned goal is being cancelled
        raise AssertionError("unreachable: _attempts raises when the time is up")


def _cancel_if_accepted(future) -> None:
    """An abandoned goal's late answer: cancel it if it was accepted."""
    handle = future.result()
    if handle is not None and handle.accepted:
        handle.cancel_goal_async()
