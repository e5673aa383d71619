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

import argparse
import sys
import time

import rclpy
from rclpy.action import ActionClient
from rclpy.utilities import remove_ros_args

from svip_msgs.action import ExecutePlan
from svip_msgs.srv import PlanTask

MATCH_S = 1.0  # a fresh client's wait before its first request (Fast DDS reply matching)


def plan_first(node, goal: str, seed: int, timeout: float):
    client = node.create_client(PlanTask, "plan_task")
    if not client.wait_for_service(timeout_sec=timeout):
        print(f"no service plan_task within {timeout:.0f} s", file=sys.stderr)
        return None
    time.sleep(MATCH_S)
    future = client.call_async(PlanTask.Request(goal=goal, seed=seed))
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout + 600.0)
    reply = future.result() if future.done() else None
    print(f"plan_task: {reply.message if reply else 'no reply'}")
    return reply.plan if reply is not None and reply.success else None


def feedback(message) -> None:
    f = message.feedback
    where = f" {f.step_index + 1}/{f.step_count} {f.step_action}" if f.step_count else ""
    print(f"feedback: {f.status}{where}: {f.message}", flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description="Plan and execute a goal (/execute_plan).")
    parser.add_argument("--goal", default="", help="PDDL goal ('': the plan's, else the default)")
    parser.add_argument("--seed", type=int, default=0, help="planner and policy seed (default 0)")
    parser.add_argument("--max-replans", type=int, default=0, help="0: executive.yaml's")
    parser.add_argument("--plan-first", action="store_true", help="send a plan from plan_task")
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for nodes")
    parser.add_argument("--result-timeout", type=float, default=900.0, help="seconds (900)")
    args = parser.parse_args(remove_ros_args(sys.argv)[1:])
    rclpy.init(args=sys.argv)
    node = rclpy.create_node("execute_plan_example")
    try:
        goal = ExecutePlan.Goal(goal=args.goal, seed=args.seed, max_replans=args.max_replans)
        if args.plan_first:
            plan = plan_first(node, args.goal, args.seed, args.timeout)
            if plan is None:
                return 1
            goal.plan = plan
        client = ActionClient(node, ExecutePlan, "execute_plan")
        if not client.wait_for_server(timeout_sec=args.timeout):
            print(f"no action execute_plan within {args.timeout:.0f} s", file=sys.stderr)
            return 1
        time.sleep(MATCH_S)
        sent = client.send_goal_async(goal, feedback_callback=feedback)
        rclpy.spin_until_future_complete(node, sent, timeout_sec=args.timeout)
        if not sent.done() or not sent.result().accepted:
            print("the goal was not accepted", file=sys.stderr)
            return 1
        handle = sent.result()
        result = handle.get_result_async()
        try:
            rclpy.spin_until_future_complete(node, result, timeout_sec=args.result_timeout)
        except KeyboardInterrupt:
            print("cancelling", file=sys.stderr)
            cancel = handle.cancel_goal_async()
            rclpy.spin_until_future_complete(node, cancel, timeout_sec=args.timeout)
            rclpy.spin_until_future_complete(node, result, timeout_sec=args.timeout)
        if not result.done():
            print("no result in time", file=sys.stderr)
            return 1
        r = result.result().result
        print(f"success: {r.success}\nmessage: {r.message}")
        print(f"steps_executed: {r.steps_executed}\nreplans: {r.replans}")
        print(f"planning_time: {r.planning_time:.2f} s")
        print(f"executed_plan: {' '.join(s.action for s in r.executed_plan.steps) or '-'}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
