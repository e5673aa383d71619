"""The console node (node `console`): the operator's console page (svip.console.page) over the
running graph.

It draws what the graph publishes: /joint_states (the arms), /perception/points (the cloud by
label), /perception/objects (boxes, frames), /perception/grippers (p_H), /scene_graph (the
graph's picture and edges), /planner/plan (a plan answered to plan_task: its steps and the
planned gripper paths). Its buttons call the graph: Reset cell -> /reset_cell, Plan ->
/plan_task, Execute -> /execute_plan (the plan shown when it is the goal's, else the goal),
Stop -> cancel the execute_plan goal, wait for it to end and for the policy's /action stream to
fall silent, then hold both arms where they are (svip.console.stop: one trajectory per arm on
/left|right/joint_trajectory from the bridge's /command onto the measured joints, made again
from a newer command when the bridge refuses it on /sim_bridge/rejected). Nothing it reads is
the simulator's truth. Parameters: config/nodes/console.yaml; the page's own settings:
config/console.yaml.

It watches the signs of life (svip_ros.liveness) of the planner (/planner/alive) and of the
bridge (/<bridge>/alive: sim_bridge, or the real cell's cell_adapter): the page's "nodes" line
says "planner lost" or "sim_bridge lost" within 2 s of its death, and "... up" again once the
restarted node serves. While the planner is lost Plan and Execute are refused, and a run it was
executing ends failed (its goal died with it); while the bridge is lost Reset and Execute are
refused, and Stop cancels the plan but says that nothing holds the arms.
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Callable

import numpy as np
from action_msgs.msg import GoalStatus
from rclpy.node import Node
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg

from svip.action_layout import ARM_JOINTS, ARMS
from svip.cell.cell_config import cell_config
from svip.cell.objects import object_registry
from svip.cell.setups import setup_names
from svip.commands.eval_svip import parse_region
from svip.console.goal_check import GoalCheck, GoalChecker
from svip.console.page import ConsolePage, PageOptions
from svip.console.plan_progress import Feedback, StepView
from svip.console.scene_view import LabelPalette, PlannedStep, gripper_path, skill_starts
from svip.console.settings import ConsoleSettings
from svip.console.stop import hold_here
from svip.planning.assembly import PlannerSources
from svip.planning.tamp import load_domain
from svip.scene_graph.settings import load_scene_graph_config
from svip_msgs.action import ExecutePlan
from svip_msgs.msg import DetectedObjects, GripperStates, Plan, SceneGraph
from svip_msgs.srv import PlanTask, ResetCell
from svip_ros import conversions as conv
from svip_ros.actions import LockedActionClient
from svip_ros.liveness import LOST, PeerWatch
from svip_ros.node import declare, guarded, run
from svip_ros.qos import COMMAND, LATCHED, RELIABLE, SENSOR

# How close (rad) the bridge's applied command must come to a hold's end for it to count.
HOLD_TOLERANCE = 1e-3
PLANNER = "planner"  # the node Plan and Execute need


class ConsoleError(RuntimeError):
    """A control could not be carried out; the message is the operator's."""


class ConsoleNode(Node):
    def __init__(self) -> None:
        super().__init__("console")
        settings = ConsoleSettings.load(declare(self, "settings", "console.yaml", "under config/"))
        port = int(declare(self, "port", -1, "page port; -1: console.yaml's, 0: any free one"))
        task = declare(self, "task", "", "the bridge's task (its setups); '': the first")
        setup = declare(self, "setup", "id", "the reset's initial setup")
        self.seed = int(declare(self, "seed", 0, "planner and policy seed of Plan and Execute"))
        planner_yaml = declare(self, "planner_config", "planner.yaml", "the planner's YAML")
        skills = [n for n in declare(self, "skills", [""], "[''] planner_config's") if n]
        regions = [r for r in declare(self, "regions", [""], "NAME:X,Y,HALF_X,HALF_Y") if r]
        self.service_timeout_s = float(declare(self, "service_timeout_s", 20.0, "reply wait"))
        self.plan_timeout_s = float(declare(self, "plan_timeout_s", 120.0, "plan_task wait"))
        rejected_topic = str(
            declare(self, "rejected_topic", "sim_bridge/rejected", "the cell's refusals")
        )
        # the node Reset, Execute and Stop's hold need: the bridge or the real cell's adapter
        self.bridge = str(declare(self, "bridge", "sim_bridge", "the cell's node (its ~/alive)"))
        self.stop_settings = settings.stop
        sources = PlannerSources(planner_config=planner_yaml, skills=tuple(skills))
        region_names = [r.name for r in load_scene_graph_config().regions]
        region_names += [parse_region(r).name for r in regions]
        self.checker = GoalChecker(
            load_domain(sources.skill_folders()), region_names, sources.planner_yaml()["goal"]
        )
        self.velocity_limits = np.asarray(cell_config().velocity_limits, dtype=float)
        self.lock = threading.Lock()
        self.joints: np.ndarray | None = None
        self.command: np.ndarray | None = None
        self.commands_heard = 0
        self.last_action = 0.0
        self.rejected: list[str] = []
        self.seen: tuple[str, ...] = ()
        self.shown_plan: tuple[str, Plan] | None = None  # (goal, plan) of the last plan_task
        self.run_handle = None
        self.run_token = 0  # which Execute the running goal is (a lost one's result is ignored)
        self.run_done = threading.Event()
        self.run_done.set()
        setups = setup_names(task or None)
        if setup not in setups:
            raise ValueError(f"setup: {setup!r} is not one of {', '.join(setups)}")
        options = PageOptions(setups, setup, port=None if port < 0 else port)
        palette = LabelPalette(settings.label_colours, settings.other_colour, object_registry())
        self.page = ConsolePage(settings, options, palette, self)
        self.pub_traj = {
            arm: self.create_publisher(JointTrajectoryMsg, f"{arm}/joint_trajectory", COMMAND)
            for arm in ARMS
        }
        self.reset_client = self.create_client(ResetCell, "reset_cell")
        self.plan_client = self.create_client(PlanTask, "plan_task")
        self.execute_client = LockedActionClient(self, ExecutePlan, "execute_plan")
        subscriptions: list[tuple[type, str, Callable, object]] = [
            (JointState, "joint_states", self.on_joints, RELIABLE),
            (PointCloud2, "perception/points", self.on_cloud, SENSOR),
            (DetectedObjects, "perception/objects", self.on_objects, RELIABLE),
            (GripperStates, "perception/grippers", self.on_grippers, RELIABLE),
            (SceneGraph, "scene_graph", self.on_graph, LATCHED),
            (Plan, "planner/plan", self.on_plan, LATCHED),
            (Float64MultiArray, "command", self.on_command, RELIABLE),
            (Float64MultiArray, "action", self.on_action, COMMAND),
            (String, rejected_topic, self.on_rejected, RELIABLE),
        ]
        for msg_type, topic, callback, qos in subscriptions:
            self.create_subscription(msg_type, topic, guarded(self, topic)(callback), qos)
        self.peers = PeerWatch(self, (PLANNER, self.bridge), self.on_peer)
        self.page.show_nodes(self.peers.summary())
        self.get_logger().info(f"console at {self.page.url}")

    # -- what the graph publishes ---------------------------------------------------------------
    def on_joints(self, msg: JointState) -> None:
        q = conv.from_joint_state(msg, conv.JOINT_NAMES)
        with self.lock:
            self.joints = q
        if not self.page.replaying:  # an open bag pauses the live view
            self.page.show_joints(q)

    def on_cloud(self, msg: PointCloud2) -> None:
        conv.check_frame(msg.header, "world", "perception/points")
        points, labels = conv.from_cloud(msg, "perception/points")
        if labels is None:
            raise ValueError("perception/points: needs the 'label' field")
        if not self.page.replaying:
            self.page.show_cloud(points, labels)

    def on_objects(self, msg: DetectedObjects) -> None:
        conv.check_frame(msg.header, "world", "perception/objects")
        objects = conv.from_detected_objects(msg)
        if not self.page.replaying:
            self.page.show_objects(objects)
        seen = tuple(sorted(objects))
        if seen != self.seen:
            self.seen = seen
            self.page.recheck_goal()

    def on_grippers(self, msg: GripperStates) -> None:
        centres = {
            g.name: conv.from_point(g.position, f"gripper {g.name}")
            for g in msg.grippers
            if np.all(np.isfinite([g.position.x, g.position.y, g.position.z]))
        }
        if not self.page.replaying:
            self.page.show_grippers(centres)

    def on_graph(self, msg: SceneGraph) -> None:
        graph, sequence = conv.from_scene_graph(msg)
        if not self.page.replaying:
            self.page.show_graph(graph, sequence)

    def on_plan(self, msg: Plan) -> None:
        steps = [
            StepView.from_arguments(
                s.action, list(s.arguments), s.kind == s.LEARNED_SKILL, list(s.subgoal)
            )
            for s in msg.steps
        ]
        planned = []
        for view, step in zip(steps, msg.steps, strict=True):
            paths = []
            for trajectory in step.trajectories:
                arm = trajectory.joint_names[0].split("_")[0] if trajectory.joint_names else ""
                if arm in ARMS:
                    path = gripper_path(arm, conv.from_joint_trajectory(trajectory, arm))
                    paths.append((arm, path))
            planned.append(PlannedStep(view.label, view.learned, tuple(paths)))
        with self.lock:
            running = not self.run_done.is_set()
        if not running:  # a run's own plans come as its feedback
            self.page.progress.show_plan(
                msg.goal, steps, f"plan: {len(steps)} steps for {msg.goal}"
            )
            self.page.show_progress()
        self.page.show_paths([p for step in planned for p in step.paths])
        self.page.show_skill_starts(skill_starts(planned))

    def on_command(self, msg: Float64MultiArray) -> None:
        command = conv.finite_vector(msg.data, len(conv.JOINT_NAMES), "command")
        with self.lock:
            self.command = command
            self.commands_heard += 1

    def on_action(self, _msg: Float64MultiArray) -> None:
        with self.lock:
            self.last_action = time.monotonic()

    def on_rejected(self, msg: String) -> None:
        with self.lock:
            self.rejected.append(msg.data)
        self.page.show_message(f"bridge: {msg.data}")

    def on_peer(self, peer: str, state: str) -> None:
        """A watched node came up or was lost: the page says so; a run of a lost planner ends."""
        self.page.show_nodes(self.peers.summary())
        self.get_logger().info(f"{peer} {state}")
        if state != LOST or peer != PLANNER:
            return
        with self.lock:
            running = not self.run_done.is_set()
            if running:
                self.run_token += 1  # the goal died with the planner: no result of it will come
                self.run_handle = None
        if running:
            self.page.progress.finish(
                False, False, "the planner was lost during the run: its goal is lost"
            )
            self.page.show_progress()
            self.run_done.set()

    def _need(self, peer: str, what: str) -> None:
        """ConsoleError when `peer` is lost (one not seen yet is waited for, as before)."""
        state, since = self.peers.state(peer)
        if state == LOST:
            at = time.strftime("%H:%M:%S", time.localtime(since))
            raise ConsoleError(
                f"{what}: the {peer} is lost (no sign of life since {at}); wait until the page "
                f"shows it up again"
            )

    # -- the controls (svip.console.page.Controls) ----------------------------------------------
    def check_goal(self, text: str) -> GoalCheck:
        return self.checker.check(text, self.seen)

    def _wait(self, ready: Callable[[], object], timeout: float, what: str):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = ready()
            if value:
                return value
            time.sleep(0.02)
        raise ConsoleError(f"no {what} within {timeout:.0f} s")

    def _call(self, client, request, timeout: float, what: str, peer: str | None = None):
        """The reply; a ConsoleError when none comes in time, or when `peer` (the server's
        node) is lost before it answers."""
        if not client.wait_for_service(timeout_sec=self.service_timeout_s):
            raise ConsoleError(f"{what}: the service {client.srv_name} is not available")
        future = client.call_async(request)

        def lost() -> bool:
            return peer is not None and self.peers.state(peer)[0] == LOST

        self._wait(lambda: future.done() or lost(), timeout, f"reply from {client.srv_name}")
        if not future.done():
            client.remove_pending_request(future)
            raise ConsoleError(f"{what}: the {peer} was lost before it answered")
        return future.result()

    def reset(self, setup: str, seed: int) -> None:
        self._need(self.bridge, "reset")
        self.page.show_message(f"resetting to {setup} seed {seed}")
        reply = self._call(
            self.reset_client, ResetCell.Request(setup=setup, seed=int(seed)),
            self.service_timeout_s, "reset", self.bridge,
        )  # fmt: skip
        if reply.success:  # a plan of the scene before is no plan of this one
            with self.lock:
                self.shown_plan = None
            self.page.show_paths([])
            self.page.show_skill_starts([])
        self.page.show_message(reply.message if reply.success else f"reset: {reply.message}")

    def plan(self, goal: str) -> None:
        self._need(PLANNER, "plan")
        self.page.show_message(f"planning {goal}")
        request = PlanTask.Request(goal=goal, seed=self.seed)
        reply = self._call(self.plan_client, request, self.plan_timeout_s, "plan", PLANNER)
        if not reply.success:
            self.page.show_message(f"plan: {reply.message}")
            return
        with self.lock:
            self.shown_plan = (goal.strip(), reply.plan)
        self.on_plan(reply.plan)
        self.page.show_message(reply.message)

    def execute(self, goal: str) -> None:
        self._need(PLANNER, "execute")
        self._need(self.bridge, "execute")
        with self.lock:
            if not self.run_done.is_set():
                raise ConsoleError("a plan is running: stop it first")
            self.run_done.clear()
            self.run_token += 1
            token, shown = self.run_token, self.shown_plan
        request = ExecutePlan.Goal(goal=goal, seed=self.seed)
        if shown is not None and shown[0] == goal.strip():
            request.plan = shown[1]  # the plan the operator looked at runs first
        progress = self.page.progress
        progress.start_run(goal)
        self.page.show_progress()
        try:
            if not self.execute_client.wait_for_server(timeout_sec=self.service_timeout_s):
                raise ConsoleError("execute: the action execute_plan is not available")
            feedback = functools.partial(self._feedback, token)
            sent = self.execute_client.send_goal_async(request, feedback_callback=feedback)
            self._wait(sent.done, self.service_timeout_s, "answer from execute_plan")
            handle = sent.result()
            if not handle.accepted:
                raise ConsoleError("execute: the planner refused the goal")
        except Exception:
            with self.lock:
                if token == self.run_token:
                    self.run_done.set()
            raise
        with self.lock:
            if token != self.run_token:  # the planner was lost meanwhile
                return
            self.run_handle = handle
        handle.get_result_async().add_done_callback(functools.partial(self._finished, token))

    def _current(self, token: int) -> bool:
        with self.lock:
            return token == self.run_token

    def _feedback(self, token: int, msg) -> None:
        if not self._current(token):
            return
        fb = msg.feedback
        self.page.progress.on_feedback(
            Feedback(fb.status, int(fb.step_index), int(fb.step_count), fb.step_action, fb.message)
        )
        self.page.show_progress()

    def _finished(self, token: int, future) -> None:
        if not self._current(token):
            return
        try:
            answer = future.result()
            result = answer.result
            cancelled = answer.status == GoalStatus.STATUS_CANCELED
            self.page.progress.finish(bool(result.success), cancelled, result.message)
            self.page.show_progress()
        finally:
            with self.lock:
                self.run_handle = None
            self.run_done.set()

    def stop(self) -> None:
        """Cancel the running plan, then hold both arms where they are."""
        try:
            self._stop()
        except Exception as exc:  # the page shows it too; the log keeps it
            self.get_logger().error(f"stop: {type(exc).__name__}: {exc}")
            raise

    def _stop(self) -> None:
        s = self.stop_settings
        cancelled = ""
        if not self.run_done.is_set():
            # a run being started: its goal is cancelled once the planner has accepted it
            handle = self._wait(lambda: self.run_handle or self.run_done.is_set(),
                                s.result_timeout_s, "the running plan's acceptance")  # fmt: skip
            if handle is not True:
                self.get_logger().info("stop: cancelling the plan")
                self.page.show_message("stopping: cancelling the plan")
                handle.cancel_goal_async()
                self._wait(self.run_done.is_set, s.result_timeout_s, "end of the cancelled plan")
                cancelled = " the plan is cancelled, but"
        self._need(self.bridge, f"stop:{cancelled} nothing holds the arms")
        # a policy's last actions may still be on their way: an action replaces a hold
        self._wait(
            lambda: time.monotonic() - self.last_action >= s.quiet_s,
            s.result_timeout_s,
            f"{s.quiet_s:.1f} s without actions",
        )
        self.hold()

    def hold(self) -> None:
        """Both arms held at the measured joints; made again from the bridge's next command
        when it refuses a hold (its start was not the command it applies by then: a trajectory
        still ran on, which a lock-stepped bridge runs faster than its commands are heard, so
        there the arms stop where that trajectory ends)."""
        s = self.stop_settings
        for _ in range(s.hold_attempts):
            self._need(self.bridge, "stop: nothing holds the arms")
            with self.lock:
                joints, command, seen = self.joints, self.command, len(self.rejected)
                heard = self.commands_heard
            if joints is None or command is None:
                raise ConsoleError("stop: no joint state or applied command heard yet")
            for arm, trajectory in hold_here(command, joints, self.velocity_limits, s.hold_speed):
                self.pub_traj[arm].publish(conv.joint_trajectory(arm, trajectory))
            outcome = self._wait(
                functools.partial(self._hold_outcome, joints, seen),
                s.hold_timeout_s,
                "the bridge's hold",
            )
            if outcome == "held":
                self.page.show_message("stopped: the arms are held where they are")
                self.get_logger().info("stop: the arms are held where they are")
                return
            if outcome == LOST:
                continue  # said by the next attempt's check
            self.get_logger().warning(f"stop: hold {outcome}; again from the next command")
            self._wait(
                functools.partial(self._heard_since, heard),
                s.hold_timeout_s,
                "the bridge's next command",
            )
        raise ConsoleError(f"stop: the bridge refused the hold {s.hold_attempts} times")

    def _heard_since(self, count: int) -> bool:
        with self.lock:
            return self.commands_heard > count

    def _hold_outcome(self, target: np.ndarray, seen_rejections: int) -> str | None:
        """'held' once the applied command is the hold's end, 'refused: ...' when the bridge
        refused it, LOST when the bridge is, else None (not yet)."""
        if self.peers.state(self.bridge)[0] == LOST:
            return LOST
        with self.lock:
            refused = self.rejected[seen_rejections:]
            now = self.command
        if refused:
            return f"refused: {refused[0]}"
        error = max(np.abs(now[ARM_JOINTS[a]] - target[ARM_JOINTS[a]]).max() for a in ARMS)
        return "held" if error < HOLD_TOLERANCE else None

    def destroy_node(self) -> None:
        self.page.close()
        super().destroy_node()


def main() -> int:
    return run(ConsoleNode, threads=4)


if __name__ == "__main__":
    raise SystemExit(main())
