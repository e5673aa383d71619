"""The scene graph monitor: Gr(s_t) from perception outputs, published on every change of
contact mode, and sub-goals watched for clients.

Subscribes: joint_states (the 14 joints: gripper openings, and p_H by forward kinematics),
perception/objects (svip_msgs/DetectedObjects: p_O and boxes) in frame `frame_id` (another
frame is refused: boxes and yaws are about its z), perception/points (PointCloud2 with a
per-point `label`: the object clouds) in `frame_id`, or, with `frame_id` world, in the camera's
optical frame (brought into the world by the latest top/camera_pose, svip_ros.frames). A
malformed message is logged and dropped. Messages are put back in time order by
svip.scene_graph.streaming.ObservationStream (one observation per joint state, perception
attached by stamp) and fed to one SceneGraphBuilder (hysteresis on every edge). Joint stamps
going backwards (a new episode, a cell reset) reset the builder.

Publishes: scene_graph (svip_msgs/SceneGraph, transient local): at every change of the graph's
structure, with `sequence` incremented, and again at publish_rate_hz;
scene_graph_monitor/progress (svip_msgs/MonitorProgress) after every input handled.
Action: wait_for_subgoal (svip_msgs/action/WaitForSubgoal): PDDL literals over Pr(G) and
(DoneBiOp skill) for the learned skills whose effects it watches (or any contact-mode change)
and a deadline in seconds of wall time; the result says whether they held
or the deadline passed. A bad request (syntax, unknown predicate or object, bad deadline) is
answered with success=false and a message saying what is wrong; the node keeps serving.

Held account across a restart: the account of held objects (svip.scene_graph.held_account) is
saved to the node's state folder (`state_dir`, else $SVIP_STATE_DIR, the launcher's; neither:
not saved) whenever what a restart needs changes (svip.scene_graph.held_state), keyed by the
cell's episode (cell/episode, latched, without the restoration count of a restored bridge). A
monitor that starts restores it on the first episode token it hears, when it is that episode's;
another episode's account, or a corrupt or foreign file, is not restored (the log says why,
naming the file). A new episode token resets the account, as the joint stamps going back do.

Effects: the skills' observable effects (effect.json in the skill folders, config/skills/<name>/,
of the skills that `skills` names; svip.skills.effects) are checked on every observation that
brings fresh perception of the skill's objects (the camera rate), debounced by an EffectWatch;
a waiting (DoneBiOp skill) is answered on the observation that completes the watch, in the input
thread.

The joint states are read on demand (svip_ros.on_demand, node `scene_graph_monitor_on_demand`,
the newest JOINT_DEPTH kept): every one that came, in order, before perception output is
handled and at each flush (every 50 ms), so that the 50 Hz stream wakes nothing in between;
an observation is made of each, as before, up to 50 ms later.

Threads: the inputs run on a single-threaded executor (in order, never starved); sub-goals are
served by a second node of the same process, `scene_graph_monitor_subgoals`, on its own
executor with one thread per waiting goal (max_goals).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import String

from svip.cell.cell_config import cell_config
from svip.files import FileError
from svip.launch.supervisor import STATE_DIR_ENV
from svip.scene_graph.builder import SceneGraphBuilder
from svip.scene_graph.graph import SceneGraph
from svip.scene_graph.held_account import HeldAccount, held_graph
from svip.scene_graph.held_state import HeldAccountFile, SavedAccount, unusable
from svip.scene_graph.observation import Observation
from svip.scene_graph.settings import Region, fixture_regions, load_scene_graph_config
from svip.scene_graph.streaming import ObservationStream
from svip.skills.effects import (
    EffectWatch,
    GraspWatchReset,
    load_effect_settings,
    load_effects,
)
from svip.skills.registry import find_skills
from svip.skills.subgoals import Subgoal, graph_entities, known_entities, parse_subgoal
from svip_msgs.action import WaitForSubgoal
from svip_msgs.msg import DetectedObjects, MonitorProgress
from svip_msgs.msg import SceneGraph as SceneGraphMsg
from svip_ros import conversions as conv
from svip_ros.cell_topics import EPISODE_TOPIC, episode_token
from svip_ros.frames import CAMERA_FRAME, WORLD, KnownFrames
from svip_ros.node import declare, guarded, serve_main
from svip_ros.on_demand import OnDemand
from svip_ros.qos import LATCHED, RELIABLE, SENSOR

MAX_GOALS = 16  # the most sub-goals one monitor may watch at the same time
# joint states kept between two reads (2 s at 50 Hz; a read comes every 50 ms): more would be
# lost, the oldest first, on a host that starved the monitor that long
JOINT_DEPTH = 100


@dataclass
class Waiter:
    """One client's sub-goal: done when its condition holds (or the mode changes)."""

    subgoal: Subgoal | None  # None: any contact-mode change
    start_sequence: int
    containers: frozenset[str] = frozenset()
    done: threading.Event = field(default_factory=threading.Event)
    graph: SceneGraph | None = None
    sequence: int = 0

    def check(
        self, graph: SceneGraph | None, sequence: int, observed: frozenset[str] = frozenset()
    ) -> bool:
        """`observed`: the skills whose effect is observed now (for DoneBiOp)."""
        if graph is None or self.done.is_set():
            return self.done.is_set()
        if self.subgoal is None:
            met = sequence > self.start_sequence
        else:
            met = self.subgoal.holds(graph, self.containers, observed)
        if met:
            self.graph, self.sequence = graph, sequence
            self.done.set()
        return met


class SceneGraphMonitor(Node):
    def __init__(self) -> None:
        super().__init__("scene_graph_monitor")
        config_name = declare(self, "config", "scene_graph.yaml", "scene graph YAML under config/")
        self.rate_hz = declare(
            self, "publish_rate_hz", 1.0, "steady re-publication rate of the latest graph (0: off)"
        )
        wait = declare(
            self,
            "wait_for_objects",
            True,
            "hold a joint state until perception output stamped at or after it has arrived",
        )
        max_wait = declare(
            self, "max_wait_s", 1.0, "longest wall time a joint state waits for perception"
        )
        objects = declare(
            self, "objects", ["peg", "socket", "pole"], "object names sub-goals may name"
        )
        self.frame_id = declare(self, "frame_id", "world", "frame of positions in scene_graph")
        depth = declare(self, "publish_depth", 50, "history depth of the scene_graph publisher")
        self.feedback_period = declare(
            self, "feedback_period_s", 0.5, "seconds between feedback messages of a sub-goal"
        )
        self.max_goals = declare(self, "max_goals", 6, "sub-goals watched at the same time")
        self.camera_period = float(
            declare(self, "camera_period_s", 0.1, "the camera's period (cell s): a watch's frame")
        )
        skills = declare(
            self,
            "skills",
            ["insert"],
            "skills (config/skills/<name>/) whose effect.json give DoneBiOp sub-goals",
        )
        if not 1 <= self.max_goals <= MAX_GOALS:
            raise ValueError(f"max_goals must be 1..{MAX_GOALS}, got {self.max_goals}")
        if self.rate_hz < 0 or self.feedback_period <= 0 or depth < 1:
            raise ValueError("publish_rate_hz >= 0, feedback_period_s > 0, publish_depth >= 1")
        if not self.camera_period > 0:
            raise ValueError(f"camera_period_s must be > 0, got {self.camera_period}")

        fixtures = tuple(f for f in declare(self, "fixtures", [""], "fixtures (the bin)") if f)
        # the run's named table regions, as the planner's (a setup's pad: its sub-goals On it)
        regions = [
            Region.parse(r)
            for r in declare(self, "regions", [""], "named regions NAME:X,Y,HALF_X,HALF_Y")
            if r
        ]
        config = load_scene_graph_config(config_name)
        if regions:
            config = config.with_regions((*config.regions, *regions))
        if fixtures:  # a task's fixtures are regions where the cell's layout puts them
            config = config.with_regions(
                (*config.regions, *fixture_regions(cell_config(), fixtures))
            )
            objects = [o for o in objects if o not in fixtures]
        self.builder = SceneGraphBuilder(config)
        self.stream = ObservationStream(wait_for_objects=wait, max_wait_s=max_wait)
        cfg = self.builder.config
        self.entities = known_entities(
            cfg.arms, [cfg.table_name, *(r.name for r in cfg.regions)], objects
        )
        self.containers = frozenset(r.name for r in cfg.regions if r.container)
        effect_settings = load_effect_settings()
        # the held objects' poses by the grasps fixed at their picks, what a skill's HELD
        # effect is read from (svip.scene_graph.held_account; `svip segment` reads the
        # demonstrations through the same account)
        grasp = self.builder.config.grasp
        self.account = HeldAccount(effect_settings.held_account, grasp.open_off, grasp.empty_below)
        folder = declare(
            self, "state_dir", "", f"where the held account is saved ('': ${STATE_DIR_ENV})"
        ) or os.environ.get(STATE_DIR_ENV, "")
        self.held_file = HeldAccountFile(folder) if folder else None
        self._saved = self._read_saved()  # restored on the first episode token, if its own
        self._episode: str | None = None  # the cell's episode token, without restorations
        self._written: int | None = None  # the account's revision the file holds
        effects = load_effects([f.path for f in find_skills().select(n for n in skills if n)])
        self.grasp_reset = GraspWatchReset()
        self.watches = {
            name: EffectWatch.from_settings(e, effect_settings) for name, e in effects.items()
        }
        self._watched: dict[str, float] = {}  # watch -> the cell's time of its last update
        self._observed: frozenset[str] = frozenset()
        self._lock = threading.Lock()
        self._graph: SceneGraph | None = None
        self._structure: frozenset | None = None
        self._sequence = 0
        self._last_time: float | None = None
        self._resets = 0
        self._waiters: list[Waiter] = []
        self._stamps = {"joints": None, "objects": None, "cloud": None}

        graph_qos = QoSProfile(
            reliability=LATCHED.reliability,
            durability=LATCHED.durability,
            history=LATCHED.history,
            depth=int(depth),
        )
        self.pub_graph = self.create_publisher(SceneGraphMsg, "scene_graph", graph_qos)
        self.pub_progress = self.create_publisher(
            MonitorProgress, "scene_graph_monitor/progress", RELIABLE
        )
        sub = self.create_subscription
        # read on demand (the module's docstring): before perception output, and at each flush
        self.on_demand = OnDemand(self)
        self.joint_states = self.on_demand.subscribe(
            JointState, "joint_states", RELIABLE, depth=JOINT_DEPTH
        )
        self._joints_in = guarded(self, "joint_states")(self.on_joints)
        camera_frame = declare(self, "camera_frame", CAMERA_FRAME, "the camera's optical frame")
        self.frames = KnownFrames(self.on_demand, camera_frame)
        sub(
            DetectedObjects,
            "perception/objects",
            guarded(self, "objects")(self.on_objects),
            RELIABLE,
        )
        sub(PointCloud2, "perception/points", guarded(self, "points")(self.on_points), SENSOR)
        sub(String, EPISODE_TOPIC, guarded(self, "episode")(self.on_episode), LATCHED)
        self.create_timer(0.05, guarded(self, "flush")(self.on_flush))
        if self.rate_hz > 0:
            self.create_timer(1.0 / self.rate_hz, self.republish)
        self.get_logger().info(
            f"monitoring {', '.join(cfg.arms)} and {', '.join(objects)}; "
            f"sub-goals on 'wait_for_subgoal'; effects of {', '.join(self.watches) or 'no skill'}"
        )

    def destroy_node(self) -> None:
        self.on_demand.close()
        super().destroy_node()

    # -- the held account across a restart (the module's docstring) ---------------------------
    def _read_saved(self) -> SavedAccount | None:
        if self.held_file is None:
            return None
        try:
            return self.held_file.read()
        except FileError as exc:
            self.get_logger().warning(f"the saved held account is not restored: {exc}")
            return None

    def on_episode(self, msg: String) -> None:
        episode = episode_token(msg.data)[0]
        if episode == self._episode:
            return  # a restored bridge's: the same episode
        first, self._episode = self._episode is None, episode
        saved, self._saved = self._saved, None
        log = self.get_logger()
        if saved is not None and (why := unusable(saved, episode)):
            log.info(f"not restoring the saved held account ({self.held_file.path}): {why}")
        elif saved is not None:
            self.account.restore(saved.state)
            held = ", ".join(f"{arm} {n}" for n, (arm, _) in self.account.grasps().items())
            log.info(
                f"restored the held account of episode {episode[:8]} from "
                f"{self.held_file.path}: holding {held or 'nothing'}"
            )
            self._written = self.account.revision  # what the file holds
            return
        if not first:  # another episode: what was held is of another scene
            self.account.reset()
            log.info(f"new episode {episode[:8]}: held account reset")
        self._save()

    def _save(self) -> None:
        """The account to the state file when it changed since the last write."""
        if self.held_file is None or self._episode is None:
            return
        if self.account.revision == self._written:
            return
        try:
            self.held_file.write(self.account.state(), self._episode)
        except OSError as exc:  # the node goes on; a restart would find the last account
            self.get_logger().error(f"the held account could not be saved: {exc}")
            return
        self._written = self.account.revision

    # -- inputs -----------------------------------------------------------------------------
    def read_joints(self) -> None:
        """Every joint state that came since the last read, in order."""
        for taken in self.joint_states.take():
            self._joints_in(taken.msg, taken.received)

    def on_joints(self, msg: JointState, received: float) -> None:
        q = conv.from_joint_state(msg, conv.JOINT_NAMES)
        self._stamps["joints"] = msg.header.stamp
        self._consume(self.stream.add_joints(conv.stamp_ns(msg.header.stamp), q, received))

    def on_objects(self, msg: DetectedObjects) -> None:
        self.read_joints()  # those that came before it go first, as they came
        conv.check_frame(msg.header, self.frame_id, "perception/objects")
        objects = conv.from_detected_objects(msg)
        self._stamps["objects"] = msg.header.stamp
        stamp = conv.stamp_ns(msg.header.stamp)
        self._consume(self.stream.add_objects(stamp, objects, time.monotonic()))

    def on_points(self, msg: PointCloud2) -> None:
        self.read_joints()
        if self.frame_id != WORLD:  # no pose of the camera in another frame is known
            conv.check_frame(msg.header, self.frame_id, "perception/points")
        points, labels = conv.from_cloud(msg, "perception/points")
        if labels is None:
            raise ValueError("perception/points: the cloud has no 'label' field")
        # a cloud in the camera's optical frame is brought into the world by the latest camera
        # pose (svip_ros.frames); any other frame is refused, naming it
        points = self.frames.to_world(msg.header, points, "perception/points")
        self._stamps["cloud"] = msg.header.stamp
        stamp = conv.stamp_ns(msg.header.stamp)
        self._consume(self.stream.add_cloud(stamp, points, labels, time.monotonic()))

    def on_flush(self) -> None:
        self.read_joints()
        if self.stream.waiting:
            self._consume(self.stream.flush(time.monotonic()), progress=False)

    def _consume(self, observations: list[Observation], progress: bool = True) -> None:
        for obs in observations:
            try:
                self._update(obs)
            except ValueError as exc:
                self.get_logger().error(f"observation at t={obs.time:.3f}: rejected: {exc}")
        if progress or observations:
            self._publish_progress()

    # -- the graph --------------------------------------------------------------------------
    def _update(self, obs: Observation) -> None:
        restarted = self._last_time is not None and obs.time <= self._last_time
        if restarted:
            self.builder.reset()
            self.account.reset()
            for watch in self.watches.values():
                watch.reset()
            self._resets += 1
            self.get_logger().info(f"time went back to {obs.time:.3f} s: builder reset")
        self._last_time = obs.time
        graph = self.builder.update(obs)
        held = self.account.update(obs, graph)
        self.grasp_reset.update(self.watches, self.account.grasps())  # a re-pick: afresh
        # an object the robot's own account holds (taken, the fingers closed on something
        # since) is AtGrasp of its gripper though its perceived box strayed from the fingers
        graph = held_graph(graph, self.account.grasps())
        self._save()
        observed = self._watch_effects(obs, graph, held)
        structure = graph.structure()
        changed = restarted or structure != self._structure
        with self._lock:
            self._graph = graph
            if changed:
                self._structure = structure
                self._sequence += 1
            if changed or observed != self._observed:
                self._observed = observed
                for waiter in self._waiters:
                    waiter.check(graph, self._sequence, observed)
            sequence = self._sequence
        if changed:
            self.pub_graph.publish(conv.scene_graph(graph, sequence, self.frame_id))
            edges = ", ".join(e.label for e in graph.edges if e.predicate != "AtConf")
            self.get_logger().info(f"G{sequence} t={obs.time:.2f}s: {edges or '(no contacts)'}")

    def _watch_effects(
        self, obs: Observation, graph: SceneGraph, held: dict[str, np.ndarray]
    ) -> frozenset[str]:
        """The skills whose effect is observed now: each watch takes the graph of every
        observation with fresh perception of both its objects (once per camera frame; joint
        states in between repeat the last frame and would count one lucky frame many times),
        with the cell's time since the last it took, in camera periods (EffectWatch.update:
        a frame that came late lands on a later joint state, and the next one may land on the
        step after it)."""
        for name, watch in self.watches.items():
            if all(obs.object_centres.get(o) is not None for o in watch.effect.objects):
                was, last = watch.observed, self._watched.get(name)
                fresh = watch.observations == 0 or last is None or obs.time <= last
                frames = 1.0 if fresh else (obs.time - last) / self.camera_period
                self._watched[name] = obs.time
                if watch.update(graph, held, frames) != was:
                    state = "observed" if watch.observed else f"lost ({watch.why})"
                    self.get_logger().info(f"effect of {name} {state} at t={obs.time:.2f}s")
        return frozenset(n for n, w in self.watches.items() if w.observed)

    def republish(self) -> None:
        with self._lock:
            graph, sequence = self._graph, self._sequence
        if graph is not None:
            self.pub_graph.publish(conv.scene_graph(graph, sequence, self.frame_id))

    def _publish_progress(self) -> None:
        zero = conv.to_stamp(0.0)
        last = self.stream.last_observation_ns
        msg = MonitorProgress(
            observations=self.stream.counts.observations,
            sequence=self._sequence,
            last_joint_state=self._stamps["joints"] or zero,
            last_objects=self._stamps["objects"] or zero,
            last_cloud=self._stamps["cloud"] or zero,
            resets=self._resets,
        )
        msg.header.frame_id = self.frame_id
        msg.header.stamp = conv.stamp_from_ns(last) if last is not None else zero
        self.pub_progress.publish(msg)

    # -- sub-goals (called from the sub-goal server's threads) -------------------------------
    def add_waiter(self, goal: WaitForSubgoal.Goal) -> Waiter:
        """A waiter for the request, registered and checked on the current graph; ValueError
        for a bad request."""
        timeout = float(goal.timeout_s)
        if not math.isfinite(timeout) or timeout < 0:
            raise ValueError(f"timeout_s must be finite and >= 0, got {goal.timeout_s}")
        condition = goal.condition.strip()
        if goal.any_change and condition:
            raise ValueError("give either a condition or any_change, not both")
        with self._lock:
            graph = self._graph
            entities = dict(self.entities)
            if graph is not None:
                entities.update(graph_entities(graph))
            subgoal = None if goal.any_change else parse_subgoal(condition, entities, self.watches)
            waiter = Waiter(subgoal, self._sequence, self.containers)
            if subgoal is not None:
                waiter.check(graph, self._sequence, self._observed)
            self._waiters.append(waiter)
        return waiter

    def remove_waiter(self, waiter: Waiter) -> None:
        with self._lock:
            self._waiters.remove(waiter)

    def current(self) -> tuple[SceneGraph | None, int]:
        with self._lock:
            return self._graph, self._sequence


class SubgoalServer(Node):
    """The wait_for_subgoal action of a monitor; a node of its own so that waiting goals never
    hold up the monitor's inputs."""

    def __init__(self, monitor: SceneGraphMonitor) -> None:
        super().__init__(f"{monitor.get_name()}_subgoals", use_global_arguments=False)
        self.monitor = monitor
        # A slot is taken when a goal is accepted and given back when its execution ends: the
        # monitor's waiters are registered only once execution starts, so goals arriving
        # together would all be accepted if acceptance counted waiters (seen with 8 at once).
        self._slots = threading.BoundedSemaphore(monitor.max_goals)
        self.action = ActionServer(
            self,
            WaitForSubgoal,
            "wait_for_subgoal",
            execute_callback=self.execute,
            goal_callback=self.on_goal,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(),
        )

    def on_goal(self, _request) -> GoalResponse:
        if not self._slots.acquire(blocking=False):
            self.get_logger().warning(f"sub-goal refused: {self.monitor.max_goals} already waiting")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _result(self, waiter: Waiter | None, started: float, **fields) -> WaitForSubgoal.Result:
        graph, sequence = self.monitor.current()
        if waiter is not None and waiter.graph is not None:
            graph, sequence = waiter.graph, waiter.sequence
        result = WaitForSubgoal.Result(elapsed_s=time.monotonic() - started, **fields)
        if graph is not None:
            result.graph = conv.scene_graph(graph, sequence, self.monitor.frame_id)
        return result

    def execute(self, goal_handle) -> WaitForSubgoal.Result:
        try:
            return self._execute(goal_handle)
        finally:
            self._slots.release()  # taken by on_goal when it accepted this goal

    def _execute(self, goal_handle) -> WaitForSubgoal.Result:
        started = time.monotonic()
        goal = goal_handle.request
        try:
            waiter = self.monitor.add_waiter(goal)
        except ValueError as exc:
            self.get_logger().warning(f"sub-goal {goal.condition!r}: bad request: {exc}")
            goal_handle.abort()
            return self._result(None, started, success=False, message=f"bad request: {exc}")
        what = "a contact-mode change" if goal.any_change else waiter.subgoal.text
        try:
            return self._wait(goal_handle, waiter, started, float(goal.timeout_s), what)
        finally:
            self.monitor.remove_waiter(waiter)

    def _wait(self, goal_handle, waiter: Waiter, started: float, timeout: float, what: str):
        deadline, period = started + timeout, self.monitor.feedback_period
        while True:
            remaining = deadline - time.monotonic()
            if waiter.done.wait(timeout=max(0.0, min(remaining, period))):
                goal_handle.succeed()
                return self._result(
                    waiter, started, success=True, message=f"{what} holds (G{waiter.sequence})"
                )
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
                return self._result(waiter, started, success=False, message="canceled")
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                goal_handle.abort()
                return self._result(
                    waiter,
                    started,
                    success=False,
                    timed_out=True,
                    message=f"deadline passed after {timeout:.2f} s: {what} does not hold",
                )
            _, sequence = self.monitor.current()
            goal_handle.publish_feedback(
                WaitForSubgoal.Feedback(sequence=sequence, remaining_s=remaining)
            )


def _spin(executor) -> None:
    with contextlib.suppress(ExternalShutdownException):
        executor.spin()


def main() -> int:
    """The monitor's inputs on this thread, its sub-goal server on a pool of its own."""
    rclpy.init(args=sys.argv)
    inputs = SingleThreadedExecutor()
    run: dict = {}  # what body made, in order, for cleanup

    def body() -> None:
        run["monitor"] = monitor = SceneGraphMonitor()
        run["server"] = server = SubgoalServer(monitor)
        run["goals"] = goals = MultiThreadedExecutor(num_threads=monitor.max_goals + 1)
        goals.add_node(server)
        run["spinner"] = threading.Thread(target=_spin, args=(goals,), daemon=True)
        run["spinner"].start()
        inputs.add_node(monitor)
        inputs.spin()

    def cleanup() -> None:
        if rclpy.ok():
            rclpy.shutdown()
        if "spinner" in run:
            run["spinner"].join(timeout=5)
        inputs.shutdown()
        if "goals" in run:
            run["goals"].shutdown()
        for name in ("server", "monitor"):
            if name in run:
                run[name].destroy_node()

    return serve_main(body, cleanup)


if __name__ == "__main__":
    raise SystemExit(main())
