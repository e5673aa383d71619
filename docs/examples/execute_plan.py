#!/usr/bin/env python3
"""Plan and execute a goal on the cell, replanning on failure: action /execute_plan
(svip_msgs/action/ExecutePlan). With --plan-first, a plan is asked of /plan_task first and
sent in the goal (it runs first; replans start from the scene as then perceived).

    python docs/examples/execute_plan.py --goal "(DoneBiOp insert)"
    python docs/examples/execute_plan.py --plan-first --seed 3

Prints every feedback message and the result; Ctrl-C cancels the goal. Exit status 0: a
result came (whatever it says); 1: the action was not there, refused the goal, or gave no
result in time. ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import sys

from example_client import NO_ANSWER, answered, call, parser, print_fields, ros_node, send_goal

from svip_msgs.action import ExecutePlan
from svip_msgs.srv import PlanTask


def plan_first(node, goal: str, seed: int, timeout: float):
    request = PlanTask.Request(goal=goal, seed=seed)
    reply = call(node, PlanTask, "plan_task", request, timeout, reply_timeout=timeout + 600.0)
    print(f"plan_task: {reply.message if reply else 'no reply'}")
    return reply.plan if reply is not None and reply.success else None


def feedback(f) -> str:
    where = f" {f.step_index + 1}/{f.step_count} {f.step_action}" if f.step_count else ""
    return f"{f.status}{where}: {f.message}"


def print_result(r) -> None:
    print_fields(r, "success", "message", "steps_executed", "replans")
    print(f"planning_time: {r.planning_time:.2f} s")
    print(f"executed_plan: {' '.join(s.action for s in r.executed_plan.steps) or '-'}")


def main() -> int:
    options = parser("Plan and execute a goal (/execute_plan).")
    options.add_argument("--goal", default="", help="PDDL goal ('': the plan's, else the default)")
    options.add_argument("--seed", type=int, default=0, help="planner and policy seed (default 0)")
    options.add_argument("--max-replans", type=int, default=0, help="0: executive.yaml's")
    options.add_argument("--plan-first", action="store_true", help="send a plan from plan_task")
    options.add_argument("--result-timeout", type=float, default=900.0, help="seconds (900)")
    args = options.parse(timeout_help="seconds to wait for nodes")
    with ros_node("execute_plan_example") as node:
        goal = ExecutePlan.Goal(goal=args.goal, seed=args.seed, max_replans=args.max_replans)
        if args.plan_first:
            plan = plan_first(node, args.goal, args.seed, args.timeout)
            if plan is None:
                return NO_ANSWER
            goal.plan = plan
        result = send_goal(
            node, ExecutePlan, "execute_plan", goal, args.timeout, args.result_timeout, feedback
        )
        return answered(result, print_result)


if __name__ == "__main__":
    sys.exit(main())
