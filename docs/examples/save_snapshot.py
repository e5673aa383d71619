#!/usr/bin/env python3
"""Save a colour picture of the simulated cell: service /save_snapshot
(svip_msgs/srv/SaveSnapshot). The bridge writes the PNG on its own machine.

    python docs/examples/save_snapshot.py --path runs/snapshot.png

Prints the reply. Exit status 0: the node answered (whatever it answered); 1: no answer in
time. ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import sys
from pathlib import Path

from example_client import answered, call, parser, print_fields, ros_node

from svip_msgs.srv import SaveSnapshot


def main() -> int:
    options = parser("A picture of the cell (/save_snapshot).")
    options.add_argument("--path", default="snapshot.png", help="PNG file (made absolute here)")
    options.add_argument("--camera", default="", help="MJCF camera ('': perception.yaml's picture)")
    options.add_argument("--width", type=int, default=0, help="pixels (0: the configured size)")
    options.add_argument("--height", type=int, default=0, help="pixels (0: the configured size)")
    args = options.parse()
    with ros_node("save_snapshot_example") as node:
        request = SaveSnapshot.Request(
            path=str(Path(args.path).resolve()),  # the bridge's working folder is not ours
            camera=args.camera,
            width=args.width,
            height=args.height,
        )
        reply = call(node, SaveSnapshot, "save_snapshot", request, args.timeout)
        return answered(reply, lambda r: print_fields(r, "success", "message"))


if __name__ == "__main__":
    sys.exit(main())
