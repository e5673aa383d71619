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

import sys

from example_client import answered, call, parser, print_fields, ros_node

from svip_msgs.srv import JudgeTrial


def print_reply(reply) -> None:
    print_fields(reply, "success", "message", "trial_success", "reason", "goal_holds")
    print(f"reward: {reply.reward} (best since the reset {reply.max_reward})")
    print_fields(reply, "obstacle_contacts", "obstacles_upright", "control_steps")
    print(f"time: {reply.time:.3f} s")
    print_fields(reply, "episode_limit_s")


def main() -> int:
    options = parser("The referee's verdict (/referee/judge_trial).")
    options.add_argument("--goal", default="", help="PDDL goal ('': (DoneBiOp insert))")
    options.add_argument(
        "--region",
        action="append",
        default=[],
        help="a region the goal names, NAME:X,Y,HALF_X,HALF_Y (m; repeatable)",
    )
    options.add_argument("--service", default="referee/judge_trial", help="the referee's name")
    args = options.parse()
    with ros_node("judge_trial_example") as node:
        request = JudgeTrial.Request(goal=args.goal, regions=args.region)
        reply = call(node, JudgeTrial, args.service, request, args.timeout)
        return answered(reply, print_reply)


if __name__ == "__main__":
    sys.exit(main())
