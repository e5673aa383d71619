#!/usr/bin/env python3
"""The referee's verdict on the trial since the last reset, for evaluations only: service
/referee/judge_trial (svip_msgs/srv/JudgeTrial). No node of the robot's graph calls it: it
reads the simulator's truth, which a real cell does not have.

    python docs/examples/judge_trial.py --goal "(DoneBiOp insert)"
    python docs/examples/judge_trial.py --goal "(On peg pad)" --region pad:0.0,0.31,0.05,0.04

Prints the reply. Exit status 0: the node answered (whatever it answered); 1: no answer in
time. ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.utilities import remove_ros_args

from svip_msgs.srv import JudgeTrial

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


def main() -> int:
    parser = argparse.ArgumentParser(description="The referee's verdict (/referee/judge_trial).")
    parser.add_argument("--goal", default="", help="PDDL goal ('': (DoneBiOp insert))")
    parser.add_argument(
        "--region",
        action="append",
        default=[],
        help="a region the goal names, NAME:X,Y,HALF_X,HALF_Y (m; repeatable)",
    )
    parser.add_argument("--service", default="referee/judge_trial", help="the referee's name")
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds to wait (30)")
    args = parser.parse_args(remove_ros_args(sys.argv)[1:])
    rclpy.init(args=sys.argv)
    node = rclpy.create_node("judge_trial_example")
    try:
        request = JudgeTrial.Request(goal=args.goal, regions=args.region)
        reply = call(node, JudgeTrial, args.service, request, args.timeout)
        if reply is None:
            return 1
        print(f"success: {reply.success}\nmessage: {reply.message}")
        print(f"trial_success: {reply.trial_success}\nreason: {reply.reason}")
        print(f"goal_holds: {reply.goal_holds}")
        print(f"reward: {reply.reward} (best since the reset {reply.max_reward})")
        print(f"obstacle_contacts: {list(reply.obstacle_contacts)}")
        print(f"obstacles_upright: {reply.obstacles_upright}")
        print(f"control_steps: {reply.control_steps}\ntime: {reply.time:.3f} s")
        print(f"episode_limit_s: {reply.episode_limit_s}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
