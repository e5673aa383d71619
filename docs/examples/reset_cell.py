#!/usr/bin/env python3
"""Reset the simulated cell to a seeded setup: service /reset_cell (svip_msgs/srv/ResetCell).

    python docs/examples/reset_cell.py --setup xyh-ood --seed 3

Prints the reply. Exit status 0: the node answered (whatever it answered); 1: no answer in
time. ROS arguments may follow --ros-args (e.g. a remapping of the service's name).
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.utilities import remove_ros_args

from svip_msgs.srv import ResetCell

# Fast DDS drops a reply when the server has not yet matched the new client's reply reader:
# a fresh client waits this long after the service appears before its first request.
MATCH_S = 1.0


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
    parser = argparse.ArgumentParser(description="Reset the cell (/reset_cell).")
    parser.add_argument("--setup", default="id", help="setup of the bridge's task (default id)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the setup (default 0)")
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds to wait (30)")
    args = parser.parse_args(remove_ros_args(sys.argv)[1:])
    rclpy.init(args=sys.argv)
    node = rclpy.create_node("reset_cell_example")
    try:
        request = ResetCell.Request(setup=args.setup, seed=args.seed)
        reply = call(node, ResetCell, "reset_cell", request, args.timeout)
        if reply is None:
            return 1
        print(f"success: {reply.success}\nmessage: {reply.message}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
