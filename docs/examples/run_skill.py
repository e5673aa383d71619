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

import sys

from example_client import answered, parser, print_fields, ros_node, send_goal

from svip_msgs.action import RunSkill


def print_result(r) -> None:
    print_fields(r, "success", "timed_out", "reason", "message", "steps")
    print(f"elapsed_s: {r.elapsed_s:.2f}")


def main() -> int:
    options = parser("Run a learned skill (/run_skill).")
    options.add_argument("--skill", default="insert", help="the runner's skill (default insert)")
    options.add_argument(
        "--deadline",
        type=float,
        default=0.0,
        help="wall seconds (0: the runner's default_timeout_s)",
    )
    options.add_argument("--seed", type=int, default=0, help="policy seed, 0..2^53-1")
    args = options.parse(timeout_help="seconds to wait for nodes")
    with ros_node("run_skill_example") as node:
        goal = RunSkill.Goal(skill=args.skill, timeout_s=args.deadline, seed=args.seed)
        result = send_goal(
            node,
            RunSkill,
            "run_skill",
            goal,
            args.timeout,
            (args.deadline or 120.0) + args.timeout,  # 120 s: the runner's max_timeout_s
            feedback=lambda f: f"{f.steps} actions, {f.elapsed_s:.2f} s",
            refused="the goal was not accepted (is a skill already running?)",
        )
        return answered(result, print_result)


if __name__ == "__main__":
    sys.exit(main())
