#!/usr/bin/env python3
"""Wait until a sub-goal holds in the scene graph monitor's graph, or for the next change of
contact mode: action /wait_for_subgoal (svip_msgs/action/WaitForSubgoal).

    python docs/examples/wait_for_subgoal.py --condition "(HandEmpty left)" --deadline 5
    python docs/examples/wait_for_subgoal.py --condition "(AtGrasp right peg)" --deadline 60
    python docs/examples/wait_for_subgoal.py --any-change --deadline 30

Prints the feedback, the result and the graph it held in; Ctrl-C cancels the goal. Exit status
0: a result came (whatever it says); 1: the action was not there, refused the goal, or gave no
result in time. ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import sys

from example_client import answered, parser, print_fields, ros_node, send_goal

from svip_msgs.action import WaitForSubgoal
from svip_msgs.msg import SceneGraphNode

KINDS = {
    SceneGraphNode.GRIPPER: "gripper",
    SceneGraphNode.REGION: "region",
    SceneGraphNode.OBJECT: "object",
}


def print_graph(graph) -> None:
    print(f"graph: G{graph.sequence}, frame {graph.header.frame_id or '-'}")
    for n in graph.nodes:
        p = n.position
        kind = KINDS.get(n.kind, n.kind)
        print(f"  node {n.name} ({kind}) at ({p.x:.3f}, {p.y:.3f}, {p.z:.3f}) m")
    for e in graph.edges:
        print(f"  edge {e.predicate}({e.parent}, {e.child})")


def print_result(r) -> None:
    print_fields(r, "success", "timed_out", "message")
    print(f"elapsed_s: {r.elapsed_s:.2f}")
    print_graph(r.graph)


def main() -> int:
    options = parser("Wait for a sub-goal (/wait_for_subgoal).")
    options.add_argument("--condition", default="", help='PDDL literals, e.g. "(HandEmpty left)"')
    options.add_argument("--any-change", action="store_true", help="the next contact-mode change")
    options.add_argument(
        "--deadline", type=float, default=5.0, help="wall seconds (0: check the current graph only)"
    )
    args = options.parse(timeout_help="seconds to wait for nodes")
    with ros_node("wait_for_subgoal_example") as node:
        goal = WaitForSubgoal.Goal(
            condition=args.condition, any_change=args.any_change, timeout_s=args.deadline
        )
        result = send_goal(
            node,
            WaitForSubgoal,
            "wait_for_subgoal",
            goal,
            args.timeout,
            args.deadline + args.timeout,
            feedback=lambda f: f"graph G{f.sequence}, {f.remaining_s:.1f} s left",
            refused="the goal was not accepted (too many sub-goals waiting?)",
        )
        return answered(result, print_result)


if __name__ == "__main__":
    sys.exit(main())
