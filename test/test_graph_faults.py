"""Graph test: nodes SIGKILLed while execute_plan runs (issue #13 item 3), on the bridge
(lock-stepped), perception, the scene graph monitor and the planner, each its own process
started by `svip launch` with `on_exit: restart`. A restarted monitor serves the next sub-goal
and the plan goes on; a bridge that comes back with the cell's state fails the step whose
trajectory died with it, within a bound, and the plan goes on by replanning. The planner never
needs more than SIGINT to stop."""

from __future__ import annotations

import os
import re
import signal
import threading
import time

import pytest
from conftest import action_result, answered_action_client, call_resent, launched, wait_for

from svip_msgs.action import ExecutePlan
from svip_msgs.srv import GetCellStatus, ResetCell

pytestmark = pytest.mark.graph

GRAPH = """
graph: {name: faults-test, restart_delay_s: 0.2}
nodes:
  - name: sim_bridge
    module: svip_sim_bridge.bridge_node
    params: nodes/sim_bridge.yaml
    parameters: {mode: lockstep, on_limit: clip}
    on_exit: restart
  - name: perception
    module: svip_perception.perception_node
    params: nodes/perception.yaml
    on_exit: restart
  - name: scene_graph_monitor
    module: svip_perception.scene_graph_monitor
    params: nodes/scene_graph_monitor.yaml
    on_exit: restart
  - name: planner
    module: svip_planner.planner_node
    params: nodes/planner.yaml
    on_exit: restart
"""


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    with launched(GRAPH, tmp_path_factory.mktemp("graph")) as handle:
        yield handle
    # the planner stopped on the launcher's SIGINT: no wait of its own held it
    assert "sending SIGTERM" not in handle.output(), handle.output()[-3000:]


def pid_of(graph, node: str) -> int | None:
    """The node's process id as the launcher last started it."""
    found = re.findall(rf"\[launch\] started {node} \(\S+\) pid (\d+)", graph.output())
    return int(found[-1]) if found else None


class KillAtStep:
    """Feedback that SIGKILLs `node` `delay_s` into the first step executed."""

    def __init__(self, graph, node: str, delay_s: float) -> None:
        self.graph, self.node, self.delay_s = graph, node, delay_s
        self.feedback: list[ExecutePlan.Feedback] = []
        self.killed_at: float | None = None
        self.after_kill: list[ExecutePlan.Feedback] = []
        self._timer: threading.Timer | None = None

    def __call__(self, msg) -> None:
        f = msg.feedback
        self.feedback.append(f)
        if self.killed_at is not None:
            self.after_kill.append(f)
        if f.status == "executing" and self._timer is None:
            self._timer = threading.Timer(self.delay_s, self.kill)
            self._timer.start()

    def kill(self) -> None:
        pid = pid_of(self.graph, self.node)
        self.killed_at = time.monotonic()
        os.kill(pid, signal.SIGKILL)


def insertion_with_a_kill(node, graph, victim: str, delay_s: float):
    """The insertion's execute_plan on id seed 0, `victim` SIGKILLed `delay_s` into its first
    step: (the client, the goal's result future, the killer with the feedback)."""
    reply = call_resent(node, ResetCell, "reset_cell", ResetCell.Request(setup="id", seed=0))
    assert reply.success, reply.message
    killer = KillAtStep(graph, victim, delay_s)
    probe = ExecutePlan.Goal(goal="(Levitate peg)")
    client = answered_action_client(node, ExecutePlan, "execute_plan", probe, timeout=120)
    goal = ExecutePlan.Goal(goal="(DoneBiOp insert)", seed=0)
    sent = client.send_goal_async(goal, feedback_callback=killer)
    handle = wait_for(lambda: sent.result() if sent.done() else None, 60, "goal accepted")
    assert handle.accepted
    return client, handle, handle.get_result_async(), killer


def test_a_bridge_back_with_its_state_fails_the_step_in_flight_and_the_plan_goes_on(
    ros_node, graph
):
    client, handle, result, killer = insertion_with_a_kill(ros_node, graph, "sim_bridge", 0.3)

    def replanning():
        failed = [i for i, f in enumerate(killer.after_kill) if "bridge died" in f.message]
        if failed and any(f.status == "replanning" for f in killer.after_kill[failed[0] :]):
            return True
        if result.done():  # ended: after a replan (whose feedback may come after the result,
            # a replan that finds no plan ends at once), not on the bridge's death
            ended = result.result().result
            if ended.replans < 1:
                pytest.fail(f"execute_plan ended without a replan: {ended.message}")
            return True
        return False

    # bounded: the status requests go unanswered until the restarted bridge answers, in the same
    # episode (restored): the trajectory in flight failed its step, and the executive replanned
    # (whether the replan finds a plan from there is the planner's, not what is tested here: on
    # CI's loaded cores one found none, "sample-grasp right peg" 30 of 30)
    wait_for(replanning, 120, "a replan after the step the bridge's death failed")
    print([f"{f.status} {f.message}" for f in killer.after_kill])
    assert graph.exits().get("sim_bridge") == 1 and "restarting sim_bridge" in graph.output()
    assert "restored the saved cell state" in graph.node_log("sim_bridge")
    status = call_resent(ros_node, GetCellStatus, "get_cell_status", GetCellStatus.Request())
    assert status.success and status.episode.endswith("+1"), status.episode
    handle.cancel_goal_async()
    wait_for(result.done, 60, "the cancelled goal's result")
    accepted, answer = action_result(client, ExecutePlan.Goal(goal="(Levitate peg)"), 60)
    assert accepted and "Levitate" in answer.message


def test_a_restarted_monitor_confirms_the_next_sub_goal_and_the_plan_goes_on(ros_node, graph):
    client, handle, result, killer = insertion_with_a_kill(
        ros_node, graph, "scene_graph_monitor", 0.2
    )

    def confirmed_after_kill():
        if result.done():  # the plan ended: it must not have been the kill that ended it
            pytest.fail(f"execute_plan ended: {result.result().result.message}")
        return any(f.status == "confirmed" for f in killer.after_kill)

    wait_for(confirmed_after_kill, 90, "a sub-goal confirmed after the monitor's death")
    assert graph.exits().get("scene_graph_monitor") == 1
    print([f"{f.status} {f.message}" for f in killer.after_kill])
    handle.cancel_goal_async()
    wait_for(result.done, 60, "the cancelled goal's result")
    assert not result.result().result.success
    # still serving
    accepted, answer = action_result(client, ExecutePlan.Goal(goal="(Levitate peg)"), 60)
    assert accepted and "Levitate" in answer.message
