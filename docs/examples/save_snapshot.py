#!/usr/bin/env python3
"""Save a colour picture of the simulated cell: service /save_snapshot
(svip_msgs/srv/SaveSnapshot). The bridge writes the PNG on its own machine.

    python docs/examples/save_snapshot.py --path runs/snapshot.png

Prints the reply. Exit status 0: the node answered (whatever it answered); 1: no answer in
time. ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import rclpy
from rclpy.utilities import remove_ros_args

from svip_msgs.srv import SaveSnapshot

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
    parser = argparse.ArgumentParser(description="A picture of the cell (/save_snapshot).")
    parser.add_argument("--path", default="snapshot.png", help="PNG file (made absolute here)")
    parser.add_argument("--camera", default="", help="MJCF camera ('': perception.yaml's picture)")
    parser.add_argument("--width", type=int, default=0, help="pixels (0: the configured size)")
    parser.add_argument("--height", type=int, default=0, help="pixels (0: the configured size)")
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds to wait (30)")
    args = parser.parse_args(remove_ros_args(sys.argv)[1:])
    rclpy.init(args=sys.argv)
    node = rclpy.create_node("save_snapshot_example")
    try:
        request = SaveSnapshot.Request(
            path=str(Path(args.path).resolve()),  # the bridge's working folder is not ours
            camera=args.camera,
            width=args.width,
            height=args.height,
        )
        reply = call(node, SaveSnapshot, "save_snapshot", request, args.timeout)
        if reply is None:
            return 1
        print(f"success: {reply.success}\nmessage: {reply.message}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
