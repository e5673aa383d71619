#!/usr/bin/env python3
"""Reset the simulated cell to a seeded setup: service /reset_cell (svip_msgs/srv/ResetCell).

    python docs/examples/reset_cell.py --setup xyh-ood --seed 3

Prints the reply. Exit status 0: the node answered (whatever it answered); 1: no answer in
time. ROS arguments may follow --ros-args (e.g. a remapping of the service's name).
"""

from __future__ import annotations

import sys

from example_client import answered, call, parser, print_fields, ros_node

from svip_msgs.srv import ResetCell


def main() -> int:
    options = parser("Reset the cell (/reset_cell).")
    options.add_argument("--setup", default="id", help="setup of the bridge's task (default id)")
    options.add_argument("--seed", type=int, default=0, help="seed of the setup (default 0)")
    args = options.parse()
    with ros_node("reset_cell_example") as node:
        request = ResetCell.Request(setup=args.setup, seed=args.seed)
        reply = call(node, ResetCell, "reset_cell", request, args.timeout)
        return answered(reply, lambda r: print_fields(r, "success", "message"))


if __name__ == "__main__":
    sys.exit(main())
