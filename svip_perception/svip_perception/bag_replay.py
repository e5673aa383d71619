"""Replay a recorded demonstration bag onto the live graph's topics.

Reads an episode bag (svip.bags.read_episode) and publishes, step by step in time order,
what the robot had: `clock`, `joint_states` (the 14 recorded joints), `perception/objects`
(svip_msgs/DetectedObjects: centres, boxes and yaw, NaN where unknown) and, at the cloud rate,
`perception/points` (the segmented cloud with its `label` field), each stamped with its
recorded time.

Pacing: `rate` 0 sends as fast as the consumer takes it, `rate` r > 0 at r times real time.
With `lockstep` (the default) each message waits for the scene graph monitor's acknowledgement
(scene_graph_monitor/progress: the cloud received, then the step's observation built) and is
sent again when none comes within ack_timeout_s (doubled at each resend of the message, up
to 4 times: a monitor slowed by a loaded machine is given time, not a queue of copies to work
through), so nothing is lost or reordered and the monitor sees exactly the offline observations
of the bag. When done it logs a summary and exits (exit_when_done), 0 on success, 1 when the
monitor stopped answering (max_retries resends of one message, 78 s at the defaults), 2 for a
bad bag.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, PointCloud2

from svip.bags import read_episode
from svip.bags.episode import Episode, ObjectSample
from svip.bags.ros_time import seconds_to_ns
from svip_msgs.msg import DetectedObjects, MonitorProgress
from svip_ros import conversions as conv
from svip_ros.node import declare
from svip_ros.qos import RELIABLE

TOLERANCE_NS = 1000  # a cloud belongs to the first step stamped at or after it (within 1 us)


class ReplayError(RuntimeError):
    """The consumer did not acknowledge a message in time."""


def objects_at(episode: Episode, k: int) -> dict[str, ObjectSample]:
    """The objects perception reported at step k (those seen), with their boxes."""
    out = {}
    for name, positions in episode.objects.items():
        if not np.all(np.isfinite(positions[k])):
            continue
        half = episode.object_half_extents.get(name)
        yaw = episode.object_yaw.get(name)
        out[name] = ObjectSample(
            position=positions[k],
            half_extents=None if half is None else half[k],
            yaw=None if yaw is None or not np.isfinite(yaw[k]) else float(yaw[k]),
        )
    return out


# the ack wait doubles at each resend of one message, at most this many times (4x)
MAX_BACKOFF_DOUBLINGS = 2


class BagReplay(Node):
    def __init__(self) -> None:
        super().__init__("bag_replay")
        self.bag = declare(self, "bag", "", "episode bag folder (rosbag2) to replay")
        self.rate = declare(self, "rate", 0.0, "0: as fast as consumed; r > 0: r x real time")
        self.lockstep = declare(
            self, "lockstep", True, "wait for the monitor's acknowledgement of every message"
        )
        self.ack_timeout = declare(
            self, "ack_timeout_s", 2.0, "resend when no ack comes in this (doubled per resend)"
        )
        self.retries = declare(self, "max_retries", 10, "resends of one message before giving up")
        self.start_timeout = declare(
            self, "start_timeout_s", 60.0, "wait this long for the subscribers before starting"
        )
        self.exit_when_done = declare(self, "exit_when_done", True, "exit after the last step")
        if not self.bag:
            raise ValueError("parameter 'bag' must name an episode bag folder")
        if self.rate < 0 or not np.isfinite(self.rate):
            raise ValueError(f"rate must be >= 0, got {self.rate}")
        self.episode = read_episode(self.bag)  # BagError (a ValueError) names the bag
        self.pub_clock = self.create_publisher(Clock, "clock", RELIABLE)
        self.pub_joints = self.create_publisher(JointState, "joint_states", RELIABLE)
        self.pub_objects = self.create_publisher(DetectedObjects, "perception/objects", RELIABLE)
        self.pub_points = self.create_publisher(PointCloud2, "perception/points", RELIABLE)
        self._progress: MonitorProgress | None = None
        self._changed = threading.Condition()
        self.create_subscription(
            MonitorProgress, "scene_graph_monitor/progress", self.on_progress, RELIABLE
        )
        self.resends = 0
        self.get_logger().info(
            f"replaying {self.bag}: {self.episode.num_steps} steps, "
            f"{0 if self.episode.clouds is None else self.episode.clouds.num_frames} clouds, "
            f"{'lock-stepped' if self.lockstep else 'not lock-stepped'}, rate {self.rate}"
        )

    def on_progress(self, msg: MonitorProgress) -> None:
        with self._changed:
            self._progress = msg
            self._changed.notify_all()

    # -- waiting ----------------------------------------------------------------------------
    def _wait_until(self, condition: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        with self._changed:
            while not condition():
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not rclpy.ok(context=self.context):
                    return False
                self._changed.wait(min(remaining, 0.1))
        return True

    def _send(self, publish: Callable[[], None], acked: Callable[[], bool], what: str) -> None:
        """Publish, and with lock-step wait for the ack, resending on silence."""
        for attempt in range(self.retries + 1):
            publish()
            wait = self.ack_timeout * 2 ** min(attempt, MAX_BACKOFF_DOUBLINGS)
            if not self.lockstep or self._wait_until(acked, wait):
                return
            self.resends += 1
            self.get_logger().warning(f"no ack for {what} (try {attempt + 1}); sending again")
        raise ReplayError(f"the monitor did not acknowledge {what} after {self.retries} resends")

    def wait_for_consumers(self) -> None:
        publishers = [self.pub_joints, self.pub_objects, self.pub_points]
        ok = self._wait_until(
            lambda: (
                all(p.get_subscription_count() > 0 for p in publishers)
                and (not self.lockstep or self.count_publishers("scene_graph_monitor/progress") > 0)
            ),
            self.start_timeout,
        )
        if not ok:
            raise ReplayError(f"no subscribers on the replay topics within {self.start_timeout} s")

    # -- replay -----------------------------------------------------------------------------
    def _stamped(self, key: str, stamp_ns: int) -> Callable[[], bool]:
        def acked() -> bool:
            p = self._progress
            return p is not None and conv.stamp_ns(getattr(p, key) if key else p.header.stamp) == (
                stamp_ns
            )

        return acked

    def _publish_cloud(self, i: int) -> int:
        clouds = self.episode.clouds
        stamp_ns = seconds_to_ns(float(clouds.times[i]))
        hdr = conv.header(0.0, "world")
        hdr.stamp = conv.stamp_from_ns(stamp_ns)
        msg = conv.cloud(clouds.points[i], clouds.labels[i], hdr)
        self._send(
            lambda: self.pub_points.publish(msg), self._stamped("last_cloud", stamp_ns), "a cloud"
        )
        return stamp_ns

    def _publish_step(self, k: int) -> None:
        ep = self.episode
        stamp_ns = seconds_to_ns(float(ep.times[k]))
        stamp = conv.stamp_from_ns(stamp_ns)
        hdr = conv.header(0.0, "world")
        hdr.stamp = stamp
        objects = conv.detected_objects(hdr, objects_at(ep, k))
        joints = conv.joint_state(0.0, ep.joint_names, ep.qpos[k])
        joints.header.stamp = stamp
        if ep.qvel is not None and np.all(np.isfinite(ep.qvel[k])):
            joints.velocity = ep.qvel[k].tolist()

        def publish() -> None:
            self.pub_clock.publish(Clock(clock=stamp))
            self.pub_objects.publish(objects)
            self.pub_joints.publish(joints)

        self._send(publish, self._stamped("", stamp_ns), f"step {k}")

    def replay(self) -> int:
        """Publish the whole episode; returns the number of steps sent."""
        self.wait_for_consumers()
        ep = self.episode
        cloud_times = (
            [] if ep.clouds is None else [seconds_to_ns(float(t)) for t in ep.clouds.times]
        )
        next_cloud = 0
        start_wall, t0 = time.monotonic(), float(ep.times[0])
        for k in range(ep.num_steps):
            if self.rate > 0:
                delay = start_wall + (float(ep.times[k]) - t0) / self.rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            stamp_ns = seconds_to_ns(float(ep.times[k]))
            while next_cloud < len(cloud_times) and cloud_times[next_cloud] <= (
                stamp_ns + TOLERANCE_NS
            ):
                self._publish_cloud(next_cloud)
                next_cloud += 1
            self._publish_step(k)
        return ep.num_steps


def _spin(executor: SingleThreadedExecutor) -> None:
    with contextlib.suppress(ExternalShutdownException):  # rclpy.shutdown() at the end
        executor.spin()


def main() -> int:
    rclpy.init(args=sys.argv)
    node = None
    executor = SingleThreadedExecutor()
    spinner = threading.Thread(target=_spin, args=(executor,), daemon=True)
    try:
        node = BagReplay()
        executor.add_node(node)
        spinner.start()
        started = time.monotonic()
        steps = node.replay()
        node.get_logger().info(
            f"replay done: {steps} steps of {node.bag} in {time.monotonic() - started:.2f} s "
            f"({node.resends} resends)"
        )
        if not node.exit_when_done:
            spinner.join()
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except ReplayError as exc:
        if not rclpy.ok():
            return 0  # interrupted while waiting
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:  # a bad bag or bad parameters
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        if rclpy.ok():
            rclpy.shutdown()  # wakes the spinning executor, which then returns
        if spinner.is_alive():
            spinner.join(timeout=5)
        executor.shutdown()
        if node is not None:
            node.destroy_node()


if __name__ == "__main__":
    raise SystemExit(main())
