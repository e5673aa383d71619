#!/usr/bin/env python3
"""Run a learned skill's policy on the cell until the scene graph monitor sees its effect or
the deadline passes: action /run_skill (svip_msgs/action/RunSkill) of the policy runner.
The planner's executive calls it for a plan's learned step; alone, the arms should already
hold the objects as the skill starts (otherwise it runs to its deadline).

    python docs/examples/run_skill.py --skill insert --deadline 8 --seed 0

Prints the feedback and the result; Ctrl-C cancels the goal. Exit status 0: a result came
(whatever it says); 1: the action was not there, refused the goal (one run at a time), or gave
no result in time. ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.action import ActionClient
from rclpy.utilities import remove_ros_args

from svip_msgs.action import RunSkill

MATCH_S = 1.0  # a fresh client's wait before its first request (Fast DDS reply matching)


def main() -> int:
    parser = argparse.ArgumentParser(description="Run a learned skill (/run_skill).")
    parser.add_argument("--skill", default="insert", help="the runner's skill (default insert)")
    parser.add_argument(
        "--deadline",
        type=float,
        default=0.0,
        help="wall seconds (0: the runner's default_timeout_s)",
    )
    parser.add_argument("--seed", type=int, default=0, help="policy seed, 0..2^53-1")
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for nodes")
    args = parser.parse_args(remove_ros_args(sys.argv)[1:])
    rclpy.init(args=sys.argv)
    node = rclpy.create_node("run_skill_example")
    try:
        client = ActionClient(node, RunSkill, "run_skill")
        if not client.wait_for_server(timeout_sec=args.timeout):
            print(f"no action run_skill within {args.timeout:.0f} s", file=sys.stderr)
            return 1
        time.sleep(MATCH_S)
        goal = RunSkill.Goal(skill=args.skill, timeout_s=args.deadline, seed=args.seed)

        def feedback(message) -> None:
            f = message.feedback
            print(f"feedback: {f.steps} actions, {f.elapsed_s:.2f} s", flush=True)

        sent = client.send_goal_async(goal, feedback_callback=feedback)
        rclpy.spin_until_future_complete(node, sent, timeout_sec=args.timeout)
        if not sent.done() or not sent.result().accepted:
            print("the goal was not accepted (is a skill already running?)", file=sys.stderr)
            return 1
        handle = sent.result()
        result = handle.get_result_async()
        wait = (args.deadline or 120.0) + args.timeout  # 120 s: the runner's max_timeout_s
        try:
            rclpy.spin_until_future_complete(node, result, timeout_sec=wait)
        except KeyboardInterrupt:
            cancel = handle.cancel_goal_async()
            rclpy.spin_until_future_complete(node, cancel, timeout_sec=args.timeout)
            rclpy.spin_until_future_complete(node, result, timeout_sec=args.timeout)
        if not result.done():
            print("no result in time", file=sys.stderr)
            return 1
        r = result.result().result
        print(f"success: {r.success}\ntimed_out: {r.timed_out}\nreason: {r.reason}")
        print(f"message: {r.message}\nsteps: {r.steps}\nelapsed_s: {r.elapsed_s:.2f}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
