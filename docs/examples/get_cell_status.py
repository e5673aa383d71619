#!/usr/bin/env python3
"""Read the cell's episode and clock: service /get_cell_status (svip_msgs/srv/GetCellStatus).

    python docs/examples/get_cell_status.py

Prints the reply. Exit status 0: the node answered (whatever it answered); 1: no answer in
time. ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import sys

from example_client import answered, call, parser, print_fields, ros_node

from svip_msgs.srv import GetCellStatus


def print_reply(reply) -> None:
    print_fields(reply, "success", "message", "setup", "seed", "control_steps")
    print(f"time: {reply.time:.3f} s (simulated, since the reset)")
    print_fields(reply, "busy_arms")


def main() -> int:
    args = parser("The cell's status (/get_cell_status).").parse()
    with ros_node("get_cell_status_example") as node:
        reply = call(node, GetCellStatus, "get_cell_status", GetCellStatus.Request(), args.timeout)
        return answered(reply, print_reply)


if __name__ == "__main__":
    sys.exit(main())
