#!/usr/bin/env python3
"""Sample switching conditions of a learned skill for the objects as perceived now: service
/get_switching_condition (svip_msgs/srv/GetSwitchingCondition). Each object's cloud is cut out
of /perception/points by its label (config/objects.yaml: peg 5, socket 6) and sent in frame
`world`; with --object NAME=LABEL choose others.

    python docs/examples/get_switching_condition.py --samples 4 --seed 0
    python docs/examples/get_switching_condition.py --skill handoff --object cube=9

Needs the perception node (the cell graph) and the switching_conditions node running. Prints
the reply. Exit status 0: the node answered (whatever it answered); 1: no cloud or no answer in
time. ROS arguments may follow --ros-args.
"""

from __future__ import annotations

import sys

import numpy as np
from example_client import NO_ANSWER, answered, call, first_message, parser, print_fields, ros_node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2, PointField

from svip_msgs.srv import GetSwitchingCondition

MIN_POINTS = 20  # per object; the service needs its encoder's k neighbours + 1 (9 shipped)


def points_and_labels(msg: PointCloud2) -> tuple[np.ndarray, np.ndarray]:
    """x, y, z (float32) and label (uint32) of /perception/points, as (N, 3) and (N,)."""
    offsets = {f.name: f.offset for f in msg.fields}
    dtype = np.dtype(
        {
            "names": ["x", "y", "z", "label"],
            "formats": ["<f4", "<f4", "<f4", "<u4"],
            "offsets": [offsets[k] for k in ("x", "y", "z", "label")],
            "itemsize": msg.point_step,
        }
    )
    data = np.frombuffer(bytes(msg.data), dtype=dtype, count=msg.width * msg.height)
    return np.stack([data["x"], data["y"], data["z"]], axis=1), data["label"].astype(int)


def xyz_cloud(points: np.ndarray, header) -> PointCloud2:
    """An unorganized float32 x, y, z cloud."""
    points = np.ascontiguousarray(points, dtype="<f4")
    fields = [
        PointField(name=a, offset=4 * i, datatype=PointField.FLOAT32, count=1)
        for i, a in enumerate("xyz")
    ]
    return PointCloud2(
        header=header,
        height=1,
        width=len(points),
        fields=fields,
        is_bigendian=False,
        point_step=12,
        row_step=12 * len(points),
        data=points.tobytes(),
        is_dense=True,
    )


def object_clouds(node, labels: dict[str, int], timeout: float):
    """(header, name -> points) of the first /perception/points that shows every object."""

    def cut(msg: PointCloud2):
        points, label = points_and_labels(msg)
        clouds = {name: points[label == value] for name, value in labels.items()}
        if all(len(c) >= MIN_POINTS for c in clouds.values()):
            return msg.header, clouds
        return None

    # perception publishes best effort: a reliable subscription would receive nothing
    return first_message(
        node, PointCloud2, "perception/points", qos_profile_sensor_data, timeout, keep=cut
    )


def print_reply(reply, clouds: dict[str, np.ndarray]) -> None:
    print_fields(reply, "success", "message")
    print("clouds sent: " + ", ".join(f"{n} {len(c)} points" for n, c in clouds.items()))
    for i, s in enumerate(reply.samples):
        print(f"sample {i}: q_pre {np.round(s.q_pre, 3).tolist()} (rad, left 6 then right 6)")
        print(f"    q_eff {np.round(s.q_eff, 3).tolist()}")
        for t in s.trajectories:
            first, last = t.poses[0].position, t.poses[-1].position
            print(
                f"    tau {t.object} by {t.gripper}: {len(t.poses)} gripper poses, "
                f"({first.x:.3f}, {first.y:.3f}, {first.z:.3f}) -> "
                f"({last.x:.3f}, {last.y:.3f}, {last.z:.3f}) m"
            )


def main() -> int:
    options = parser("Switching conditions (/get_switching_condition).")
    options.add_argument("--skill", default="insert", help="the node's skill (default insert)")
    options.add_argument(
        "--object",
        action="append",
        default=[],
        metavar="NAME=LABEL",
        help="an object and its label (default peg=5 socket=6; repeatable)",
    )
    options.add_argument("--samples", type=int, default=4, help="1..max_samples (default 4)")
    options.add_argument(
        "--seed", type=int, default=0, help="sampler seed: same request, same samples"
    )
    args = options.parse()
    labels = dict(
        (n, int(v)) for n, v in (o.split("=", 1) for o in args.object or ["peg=5", "socket=6"])
    )
    with ros_node("get_switching_condition_example") as node:
        seen = object_clouds(node, labels, args.timeout)
        if seen is None:
            print(
                f"no /perception/points showing {sorted(labels)} within {args.timeout:.0f} s",
                file=sys.stderr,
            )
            return NO_ANSWER
        header, clouds = seen  # header.frame_id is 'world': the service takes no other frame
        request = GetSwitchingCondition.Request(
            skill=args.skill,
            object_names=list(clouds),
            object_clouds=[xyz_cloud(c, header) for c in clouds.values()],
            num_samples=args.samples,
            seed=args.seed,
        )
        reply = call(node, GetSwitchingCondition, "get_switching_condition", request, args.timeout)
        return answered(reply, lambda r: print_reply(r, clouds))


if __name__ == "__main__":
    sys.exit(main())
