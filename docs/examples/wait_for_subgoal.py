#!/usr/bin/env python3
"""Wait until a sub-goal holds in the scene graph monitor's graph, or for the next change of
contact mode: action /wait_for_subgoal (svip_msgs/action/WaitForSubgoal).

    python docs/examples/wait_for_subgoal.py --condition "(HandEmpty left)" --deadline 5
    python docs/examples/wait_for_subgoal.py --condition "(AtGrasp right peg)" --deadline 60
    python docs/examples/wait_for_subgoal.py --any-change --deadline 30

Prints the feedback, the result and the graph it held in. Exit status 0: a result came
(whatever it says); 1: the action was not there, refused the goal, or gave no result in time.
ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.action import ActionClient
from rclpy.utilities import remove_ros_args

from svip_msgs.action import WaitForSubgoal
from svip_msgs.msg import SceneGraphNode

MATCH_S = 1.0  # a fresh client's wait before its first request (Fast DDS reply matching)
KINDS = {
    SceneGraphNode.GRIPPER: "gripper",
    SceneGraphNode.REGION: "region",
    SceneGraphNode.OBJECT: "object",
}


def main() -> int:
    parser = argparse.ArgumentParser(description="Wait for a sub-goal (/wait_for_subgoal).")
    parser.add_argument("--condition", default="", help='PDDL literals, e.g. "(HandEmpty left)"')
    parser.add_argument("--any-change", action="store_true", help="the next contact-mode change")
    parser.add_argument(
        "--deadline", type=float, default=5.0, help="wall seconds (0: check the current graph only)"
    )
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for nodes")
    args = parser.parse_args(remove_ros_args(sys.argv)[1:])
    rclpy.init(args=sys.argv)
    node = rclpy.create_node("wait_for_subgoal_example")
    try:
        client = ActionClient(node, WaitForSubgoal, "wait_for_subgoal")
        if not client.wait_for_server(timeout_sec=args.timeout):
            print(f"no action wait_for_subgoal within {args.timeout:.0f} s", file=sys.stderr)
            return 1
        time.sleep(MATCH_S)
        goal = WaitForSubgoal.Goal(
            condition=args.condition, any_change=args.any_change, timeout_s=args.deadline
        )

        def feedback(message) -> None:
            f = message.feedback
            print(f"feedback: graph G{f.sequence}, {f.remaining_s:.1f} s left", flush=True)

        sent = client.send_goal_async(goal, feedback_callback=feedback)
        rclpy.spin_until_future_complete(node, sent, timeout_sec=args.timeout)
        if not sent.done() or not sent.result().accepted:
            print("the goal was not accepted (too many sub-goals waiting?)", file=sys.stderr)
            return 1
        result = sent.result().get_result_async()
        rclpy.spin_until_future_complete(node, result, timeout_sec=args.deadline + args.timeout)
        if not result.done():
            print("no result in time", file=sys.stderr)
            return 1
        r = result.result().result
        print(f"success: {r.success}\ntimed_out: {r.timed_out}\nmessage: {r.message}")
        print(f"elapsed_s: {r.elapsed_s:.2f}")
        print(f"graph: G{r.graph.sequence}, frame {r.graph.header.frame_id or '-'}")
        for n in r.graph.nodes:
            p = n.position
            kind = KINDS.get(n.kind, n.kind)
            print(f"  node {n.name} ({kind}) at ({p.x:.3f}, {p.y:.3f}, {p.z:.3f}) m")
        for e in r.graph.edges:
            print(f"  edge {e.predicate}({e.parent}, {e.child})")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
