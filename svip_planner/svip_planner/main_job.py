"""The main job: bring the node graph up on the simulated cell, run a task, report, shut down.

Until the planner and the executive are in the graph, the task is the bring-up check an
operator would do: reset the cell to a seeded setup, watch the perception nodes report the
objects and grippers the camera sees, save a picture of the scene, and stop the graph cleanly.
"""

from __future__ import annotations

import argparse
import os
import random
import sys
import threading
import time
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor

from svip.launch import Supervisor, load_graph
from svip_msgs.msg import DetectedObjects, GripperStates
from svip_msgs.srv import GetCellStatus, ResetCell, SaveSnapshot
from svip_ros.qos import RELIABLE

ROOT = Path(__file__).resolve().parents[2]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="svip main",
        description="Bring the SViP node graph up on the simulated ALOHA cell, reset it to a "
        "seeded setup, report what the cell perceives, save a picture and shut down.",
    )
    parser.add_argument("--graph", default="graphs/cell.yaml", help="graph file under config/")
    parser.add_argument("--setup", default="xyh-ood", help="setup to reset to (default xyh-ood)")
    parser.add_argument("--seed", type=int, default=3, help="seed of the setup (default 3)")
    parser.add_argument("--out", default="runs/main", help="output folder (default runs/main)")
    parser.add_argument("--timeout", type=float, default=90.0, help="seconds to wait for nodes")
    return parser.parse_args(argv)


class Client:
    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("svip_main", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.latest: dict[str, object] = {}
        self.node.create_subscription(
            DetectedObjects, "perception/objects", lambda m: self.latest.update(objects=m), RELIABLE
        )
        self.node.create_subscription(
            GripperStates, "perception/grippers", lambda m: self.latest.update(grippers=m), RELIABLE
        )
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def call(self, srv_type, name: str, request, timeout: float):
        client = self.node.create_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {name} did not appear within {timeout:.0f} s")
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done():
            if time.monotonic() > deadline:
                raise TimeoutError(f"no reply from {name} within {timeout:.0f} s")
            time.sleep(0.02)
        return future.result()

    def wait_for(self, key: str, since: float, timeout: float):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.latest.get(key)
            if msg is not None and msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 >= since:
                return msg
            time.sleep(0.05)
        raise TimeoutError(f"no {key} message within {timeout:.0f} s")

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def report(client: Client, args: argparse.Namespace, out: Path) -> bool:
    client.latest.clear()  # only what is perceived after the reset counts
    reply = client.call(
        ResetCell, "reset_cell", ResetCell.Request(setup=args.setup, seed=args.seed), args.timeout
    )
    print(f"[main] reset: {reply.message}")
    if not reply.success:
        return False
    status = client.call(GetCellStatus, "get_cell_status", GetCellStatus.Request(), args.timeout)
    objects = client.wait_for("objects", 0.0, args.timeout)
    grippers = client.wait_for("grippers", 0.0, args.timeout)
    print(f"[main] cell: setup {status.setup} seed {status.seed}, {status.message}")
    for o in objects.objects:
        p = o.position
        print(
            f"[main] sees {o.name:7s} at ({p.x:+.3f}, {p.y:+.3f}, {p.z:+.3f}) m, "
            f"yaw {o.yaw:+.2f} rad, {o.num_points} points"
        )
    for g in grippers.grippers:
        p = g.position
        print(
            f"[main] sees gripper {g.name:5s} at ({p.x:+.3f}, {p.y:+.3f}, {p.z:+.3f}) m, "
            f"opening {g.opening:.2f}"
        )
    picture = out / f"{args.setup}-{args.seed}.png"
    shot = client.call(
        SaveSnapshot,
        "save_snapshot",
        SaveSnapshot.Request(path=str(picture.resolve())),
        args.timeout,
    )
    print(f"[main] picture: {shot.message}")
    return shot.success and len(objects.objects) > 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out = (ROOT / args.out) if not Path(args.out).is_absolute() else Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(1, 100)))
    spec = load_graph(args.graph)
    supervisor = Supervisor(spec, out / "logs" / time.strftime("%Y%m%d-%H%M%S"))
    supervisor.start()
    client = Client()
    ok = False
    try:
        ok = report(client, args, out)
    except (TimeoutError, ValueError) as exc:
        print(f"[main] failed: {exc}")
    except KeyboardInterrupt:
        print("[main] interrupted")
    finally:
        client.close()
        supervisor.stop()
    print(f"[main] {'done' if ok else 'FAILED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
