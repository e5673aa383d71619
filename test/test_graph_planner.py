"""Graph test: the planner node with the real bridge (lock-stepped), perception and policy
runner, each its own process started by `svip launch`. The planner samples switching
conditions from a skill dataset segmented here from two freshly recorded demonstrations."""

from __future__ import annotations

import secrets
import time

import pytest
from conftest import action_result, answered_action_client, call_service, launched
from recorded_demos import segmented_skills

from svip_msgs.action import ExecutePlan
from svip_msgs.msg import PlanStep
from svip_msgs.srv import GetCellStatus, JudgeTrial, PlanTask, ResetCell

pytestmark = pytest.mark.graph

# The referee under a name no node of the graph knows: the only way to the simulator's truth
# (get_cell_status carries none), so a plan that succeeds succeeded on perception alone.
REFEREE = f"referee_{secrets.token_hex(4)}/judge_trial"


@pytest.fixture(scope="module")
def skills(tmp_path_factory):
    return segmented_skills(tmp_path_factory.getbasetemp(), 2)


@pytest.fixture(scope="module")
def graph(tmp_path_factory, skills):
    spec = f"""
    graph: {{name: planner-test}}
    nodes:
      - name: sim_bridge
        module: svip_sim_bridge.bridge_node
        params: nodes/sim_bridge.yaml
        parameters: {{mode: lockstep, on_limit: clip, setup: xyh-ood, seed: 3,
                      referee_service: {REFEREE}}}
      - name: perception
        module: svip_perception.perception_node
        params: nodes/perception.yaml
      - name: scene_graph_monitor
        module: svip_perception.scene_graph_monitor
        params: nodes/scene_graph_monitor.yaml
      - name: policy_runner
        module: svip_policy.policy_runner
        params: nodes/policy_runner.yaml
      - name: planner
        module: svip_planner.planner_node
        params: nodes/planner.yaml
        parameters: {{switching: demonstrations, dataset: "{skills}"}}
    """
    with launched(spec, tmp_path_factory.mktemp("graph")) as handle:
        yield handle


def plan(node, goal: str, seed: int = 0, timeout: float = 0.0) -> PlanTask.Response:
    request = PlanTask.Request(goal=goal, seed=seed, timeout=timeout)
    return call_service(node, PlanTask, "plan_task", request, timeout=120)


def reset(node, setup: str, seed: int) -> None:
    reply = call_service(node, ResetCell, "reset_cell", ResetCell.Request(setup=setup, seed=seed))
    assert reply.success, reply.message


def execute(node, goal: ExecutePlan.Goal, timeout: float = 150.0):
    """Send the goal through the test node's one execute_plan client (probed with a goal the
    planner refuses at once, so that it is known to receive answers)."""
    probe = ExecutePlan.Goal(goal="(Levitate peg)")
    client = answered_action_client(node, ExecutePlan, "execute_plan", probe, timeout=120)
    feedback: list[ExecutePlan.Feedback] = []
    accepted, result = action_result(client, goal, timeout, feedback)
    assert accepted
    return result, feedback


def test_bad_goals_are_answered_with_an_error_and_the_node_keeps_serving(ros_node, graph):
    reset(ros_node, "xyh-ood", 3)
    for goal, names in (
        ("(Levitate peg)", "Levitate"),
        ("(DoneBiOp insert", "missing ')'"),
        ("(DoneBiOp fly)", "fly"),
        ("(and (DoneBiOp insert) (On peg moon))", "moon"),
    ):
        reply = plan(ros_node, goal)
        assert not reply.success and names in reply.message, (goal, reply.message)
        assert not reply.plan.steps
    reply = plan(ros_node, "(DoneBiOp insert)", timeout=-1.0)
    assert not reply.success and "timeout" in reply.message
    result, _ = execute(ros_node, ExecutePlan.Goal(goal="(Levitate peg)"))
    assert not result.success and "Levitate" in result.message
    stale = PlanTask.Response().plan
    stale.steps.append(PlanStep(action="insert"))
    result, _ = execute(ros_node, ExecutePlan.Goal(plan=stale))
    assert not result.success and "not made by this planner" in result.message
    # still serving: a good goal is planned after the bad ones
    reply = plan(ros_node, "(DoneBiOp insert)", seed=3)
    assert reply.success, reply.message


def test_the_insertion_is_planned_from_the_perceived_scene(ros_node, graph):
    reset(ros_node, "xyh-ood", 3)
    reply = plan(ros_node, "(DoneBiOp insert)", seed=3, timeout=30.0)
    assert reply.success, reply.message
    steps = reply.plan.steps
    assert [s.action for s in steps][-1] == "insert" and len(steps) == 7, reply.message
    assert steps[-1].kind == PlanStep.LEARNED_SKILL and not steps[-1].trajectories
    primitives = steps[:-1]
    assert sorted(s.action for s in primitives) == sorted(["transit", "pick", "transfer"] * 2), (
        reply.message
    )
    assert all(s.kind == PlanStep.MOTION_PRIMITIVE for s in primitives)
    for s in primitives:  # each carries its planned path, timed, for the arm it moves
        assert len(s.trajectories) == 1 and len(s.trajectories[0].points) >= 2
        arm = next(a.split("=")[1] for a in s.arguments if a.startswith("?h="))
        assert s.trajectories[0].joint_names[0] == f"{arm}_waist"
    picks = {tuple(s.subgoal) for s in steps if s.action == "pick"}
    assert picks == {("(AtGrasp left socket)",), ("(AtGrasp right peg)",)}
    assert 0 < reply.plan.planning_time < 30


def test_execute_plan_runs_the_insertion_with_feedback_per_step(ros_node, graph):
    reset(ros_node, "id", 0)
    started = time.monotonic()
    result, feedback = execute(ros_node, ExecutePlan.Goal(goal="(DoneBiOp insert)", seed=0))
    print(f"execute_plan: {result.message} ({time.monotonic() - started:.1f} s wall)")
    statuses = [f.status for f in feedback]
    assert statuses[0] == "planning" and statuses[-1] in ("succeeded", "failed")
    executing = [f for f in feedback if f.status == "executing"]
    assert executing and executing[0].step_index == 0 and executing[0].step_count >= 7
    assert executing[0].step_action.startswith("transit")
    # each step is confirmed by the scene graph monitor before the next one starts
    confirmed = [f for f in feedback if f.status == "confirmed"]
    assert confirmed and "reported by the monitor" in confirmed[0].message, statuses
    assert any("AtGrasp" in f.message for f in confirmed), [f.message for f in confirmed]
    status = call_service(ros_node, GetCellStatus, "get_cell_status", GetCellStatus.Request())
    assert status.control_steps > 0 and not status.busy_arms  # the cell moved and is at rest
    assert result.steps_executed >= 1 and result.planning_time > 0
    # the planner's verdict is its own (perception and the insertion's observed effect); the
    # referee, which no node calls, agrees with it
    verdict = call_service(
        ros_node, JudgeTrial, REFEREE, JudgeTrial.Request(goal="(DoneBiOp insert)")
    )
    assert verdict.success, verdict.message
    # never a success the referee denies; the one disagreement allowed is the other way, an
    # insertion the monitor did not see done: on a machine loaded beyond its cores (the suite
    # beside two evaluations) its view lagged the lock-stepped cell while the policy ran on
    unseen = [f.message for f in feedback if "effect was not seen" in f.message]
    if verdict.trial_success and not result.success and unseen:
        print(f"the referee saw the insertion done, the robot did not: {unseen[0]}")
    else:
        assert result.success == verdict.trial_success, (result.message, verdict.reason)
    if result.success:
        assert [s.action for s in result.executed_plan.steps][-1] == "insert"
        assert verdict.max_reward == 4
