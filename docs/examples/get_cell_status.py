#!/usr/bin/env python3
"""Read the cell's episode and clock: service /get_cell_status (svip_msgs/srv/GetCellStatus).

    python docs/examples/get_cell_status.py

Prints the reply. Exit status 0: the node answered (whatever it answered); 1: no answer in
time. ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.utilities import remove_ros_args

from svip_msgs.srv import GetCellStatus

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
    parser = argparse.ArgumentParser(description="The cell's status (/get_cell_status).")
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds to wait (30)")
    args = parser.parse_args(remove_ros_args(sys.argv)[1:])
    rclpy.init(args=sys.argv)
    node = rclpy.create_node("get_cell_status_example")
    try:
        reply = call(node, GetCellStatus, "get_cell_status", GetCellStatus.Request(), args.timeout)
        if reply is None:
            return 1
        print(f"success: {reply.success}\nmessage: {reply.message}")
        print(f"setup: {reply.setup}\nseed: {reply.seed}\ncontrol_steps: {reply.control_steps}")
        print(f"time: {reply.time:.3f} s (simulated, since the reset)")
        print(f"busy_arms: {list(reply.busy_arms)}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
