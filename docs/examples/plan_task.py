#!/usr/bin/env python3
"""Ask the planner for a plan from the scene as perceived now: service /plan_task
(svip_msgs/srv/PlanTask). The plan is not executed (execute_plan.py does that).

    python docs/examples/plan_task.py --goal "(DoneBiOp insert)" --seed 0
    python docs/examples/plan_task.py --goal "(On peg table)"    # holds already: 0 steps

Prints the reply and the plan's steps. Exit status 0: the node answered (whatever it
answered); 1: no answer in time. ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.utilities import remove_ros_args

from svip_msgs.msg import PlanStep
from svip_msgs.srv import PlanTask

MATCH_S = 1.0  # a fresh client's wait before its first request (Fast DDS reply matching)


def call(node, srv_type, name: str, request, timeout: float):
    """The service's reply, or None when it is not there or does not answer within timeout."""
    client = node.create_client(srv_type, name)
    if not client.wait_for_service(timeout_sec=timeout):
        print(f"no service {name} within {timeout:.0f} s", file=sys.stderr)
        return None
    time.sleep(MATCH_S)
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done():
        print(f"no reply from {name} within {timeout:.0f} s", file=sys.stderr)
        return None
    return future.result()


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


def main() -> int:
    parser = argparse.ArgumentParser(description="A plan for a goal (/plan_task).")
    parser.add_argument("--goal", default="", help="PDDL goal ('': planner.yaml's default)")
    parser.add_argument("--seed", type=int, default=0, help="planner seed, 0..2^53-1 (default 0)")
    parser.add_argument(
        "--planning-time",
        type=float,
        default=0.0,
        help="planning limit in s (0: the node's default)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=30.0,
        help="seconds to wait for the service, and for its reply beyond the planning limit",
    )
    args = parser.parse_args(remove_ros_args(sys.argv)[1:])
    rclpy.init(args=sys.argv)
    node = rclpy.create_node("plan_task_example")
    try:
        request = PlanTask.Request(goal=args.goal, timeout=args.planning_time, seed=args.seed)
        limit = args.planning_time or 600.0  # the node's longest (max_plan_timeout_s)
        reply = call(node, PlanTask, "plan_task", request, args.timeout + limit)
        if reply is None:
            return 1
        print(f"success: {reply.success}\nmessage: {reply.message}")
        if reply.success:
            print_plan(reply.plan)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
