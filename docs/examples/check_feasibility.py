#!/usr/bin/env python3
"""Predict whether a learned skill started from a configuration keeps clear of obstacles:
service /check_feasibility (svip_msgs/srv/CheckFeasibility), the validator and SafeBiOp.
The start configuration is the arms' current one (/joint_states) unless --joints gives 12
numbers; the default obstacle is the `unsafe` setup's pole standing at (0, 0.5). The validator
was trained at the skill's start configurations (get_switching_condition's q_pre): far from
them, as at the arms' home pose, its distances mean nothing.

    python docs/examples/check_feasibility.py
    python docs/examples/check_feasibility.py --cylinder pole,0.0,0.5,0.15,0.0175,0.15 \
        --box crate,0.1,0.4,0.05,0.05,0.05,0.05 --margin 0.03

shape_feature (svip_msgs/Obstacle, 5 numbers, metres): box [1, 0, half_x, half_y, half_z],
cylinder (upright) [0, 1, radius, half_height, 0], sphere [0, 0, radius, 0, 0]; position is the
shape's centre in `world`. Prints the reply. Exit status 0: the node answered (whatever it
answered); 1: no joint state or no answer in time. ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import sys

from example_client import NO_ANSWER, answered, call, first_message, parser, print_fields, ros_node
from geometry_msgs.msg import Point
from sensor_msgs.msg import JointState

from svip_msgs.msg import Obstacle
from svip_msgs.srv import CheckFeasibility

ARM_JOINTS = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")
JOINTS = [f"{arm}_{j}" for arm in ("left", "right") for j in ARM_JOINTS]


def obstacle(text: str, kind: str) -> Obstacle:
    name, *numbers = text.split(",")
    values = [float(v) for v in numbers]
    sizes = {"box": 3, "cylinder": 2}[kind]
    if len(values) != 3 + sizes:
        raise SystemExit(f"--{kind} {text}: NAME,X,Y,Z and {sizes} sizes")
    position, size = values[:3], values[3:]
    feature = [1.0, 0.0, *size] if kind == "box" else [0.0, 1.0, *size, 0.0]
    return Obstacle(
        name=name,
        position=Point(x=position[0], y=position[1], z=position[2]),
        shape_feature=feature,
    )


def print_reply(reply, obstacles: list[Obstacle]) -> None:
    print_fields(reply, "success", "message")
    m = len(obstacles)
    for i, safe in enumerate(reply.safe):
        row = reply.predicted_distance[i * m : (i + 1) * m]
        distances = ", ".join(f"{o.name} {d:.3f} m" for o, d in zip(obstacles, row, strict=True))
        print(f"configuration {i}: safe {safe}; predicted closest distance: {distances}")


def main() -> int:
    options = parser("SafeBiOp of start configurations (/check_feasibility).")
    options.add_argument("--skill", default="insert", help="the node's skill (default insert)")
    options.add_argument(
        "--joints",
        type=float,
        nargs=12,
        metavar="Q",
        help="a start configuration, rad: left 6 then right 6 (default: /joint_states)",
    )
    options.add_argument("--cylinder", action="append", default=[], metavar="NAME,X,Y,Z,R,HALF_H")
    options.add_argument("--box", action="append", default=[], metavar="NAME,X,Y,Z,HX,HY,HZ")
    options.add_argument("--margin", type=float, default=0.0, help="m (0: the node's margin)")
    args = options.parse()
    obstacles = [
        obstacle(c, "cylinder") for c in args.cylinder or ["pole,0.0,0.5,0.15,0.0175,0.15"]
    ]
    obstacles += [obstacle(b, "box") for b in args.box]
    with ros_node("check_feasibility_example") as node:
        if args.joints:
            start = JointState(name=JOINTS, position=list(args.joints))
        else:  # 14 joints: the 12 arm joints are used
            start = first_message(node, JointState, "joint_states", 10, args.timeout)
            if start is None:
                print("no /joint_states in time", file=sys.stderr)
                return NO_ANSWER
        request = CheckFeasibility.Request(
            skill=args.skill, start_configurations=[start], obstacles=obstacles, margin=args.margin
        )
        reply = call(node, CheckFeasibility, "check_feasibility", request, args.timeout)
        return answered(reply, lambda r: print_reply(r, obstacles))


if __name__ == "__main__":
    sys.exit(main())
