#!/usr/bin/env python3
"""Ask the planner for a plan from the scene as perceived now: service /plan_task
(svip_msgs/srv/PlanTask). The plan is not executed (execute_plan.py does that).

    python docs/examples/plan_task.py --goal "(DoneBiOp insert)" --seed 0
    python docs/examples/plan_task.py --goal "(On peg table)"    # holds already: 0 steps

Prints the reply and the plan's steps. Exit status 0: the node answered (whatever it
answered); 1: no answer in time. ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import sys

from example_client import answered, call, parser, print_fields, ros_node

from svip_msgs.msg import PlanStep
from svip_msgs.srv import PlanTask


def duration(trajectory) -> float:
    end = trajectory.points[-1].time_from_start
    return end.sec + end.nanosec * 1e-9


def print_plan(plan) -> None:
    print(f"goal: {plan.goal}\nplanning_time: {plan.planning_time:.2f} s")
    for i, step in enumerate(plan.steps):
        kind = "learned skill" if step.kind == PlanStep.LEARNED_SKILL else "motion primitive"
        paths = ", ".join(
            f"{t.joint_names[0].split('_')[0]} {len(t.points)} points {duration(t):.1f} s"
            for t in step.trajectories
            if t.points
        )
        print(f"step {i}: {step.action} ({kind}) {' '.join(step.arguments)}")
        print(f"    sub-goal: {' '.join(step.subgoal) or '-'}; paths: {paths or '-'}")


def print_reply(reply) -> None:
    print_fields(reply, "success", "message")
    if reply.success:
        print_plan(reply.plan)


def main() -> int:
    options = parser("A plan for a goal (/plan_task).")
    options.add_argument("--goal", default="", help="PDDL goal ('': planner.yaml's default)")
    options.add_argument("--seed", type=int, default=0, help="planner seed, 0..2^53-1 (default 0)")
    options.add_argument(
        "--planning-time",
        type=float,
        default=0.0,
        help="planning limit in s (0: the node's default)",
    )
    args = options.parse(
        timeout_help="seconds to wait for the service, and for its reply beyond the planning limit",
    )
    with ros_node("plan_task_example") as node:
        request = PlanTask.Request(goal=args.goal, timeout=args.planning_time, seed=args.seed)
        limit = args.planning_time or 600.0  # the node's longest (max_plan_timeout_s)
        reply = call(node, PlanTask, "plan_task", request, args.timeout, args.timeout + limit)
        return answered(reply, print_reply)


if __name__ == "__main__":
    sys.exit(main())
