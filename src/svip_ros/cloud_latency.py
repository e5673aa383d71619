"""`svip bench cloud-latency`: how long a labelled point cloud takes from one process to another,
with both in one network namespace and across two (svip.launch.netns: two hosts on a bridge,
as test_graph_hosts runs the graph), over the graph's UDP transport, with Fast DDS's default
socket buffers and with the large-data settings of the README ("The graph across machines").

Each case is a publisher and a subscriber process (`python -m svip_ros.cloud_latency pub|sub`)
on a ROS domain of their own: clouds of each size of SIZES (the cell's voxel-filtered
/perception/points, about 11 650 points; 100 000 points; a whole 640 x 480 frame) as
svip_ros.conversions builds them (x, y, z float32 and a uint32 label: 16 bytes a point), at the
camera's 10 Hz, on `perception/points`' QoS (SENSOR: best effort, keep last 5), WARMUP first
and then COUNT of each size. The stamp is the wall clock just before `publish` (the message
made beforehand); the subscriber's callback takes its latency from it (one clock: the
namespaces share the machine's). Printed per case and size: the median, 90th percentile and
maximum latency and how many of the clouds arrived. Without root (no namespaces) only the
first case runs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from svip.launch import domains

SIZES = (11650, 100_000, 640 * 480)
WARMUP = 5  # clouds of each size sent first, not counted (matching, first allocations)
COUNT = 40  # clouds of each size measured
RATE_HZ = 10.0  # the bridge's camera rate
TOPIC = "bench/points"
UDP = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
# the large-data settings: 4 MB socket buffers (a graph's socket_buffer_mb: 4), within the
# kernel's net.core.rmem_max / wmem_max
LARGE = {**UDP, "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4?sockets_size=4MB"}
DONE_S = 1.0  # the publisher stays this long after its last message


def _publisher(count: int, warmup: int, rate_hz: float) -> None:
    import rclpy
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Header

    from svip_ros.conversions import cloud
    from svip_ros.qos import SENSOR

    rclpy.init()
    node = rclpy.create_node("cloud_latency_pub")
    pub = node.create_publisher(PointCloud2, TOPIC, SENSOR)
    rng = np.random.default_rng(0)
    deadline = time.monotonic() + 60.0
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if pub.get_subscription_count() < 1:
        raise SystemExit("no subscriber matched within 60 s")
    period = 1.0 / rate_hz
    sent = {}
    for size in SIZES:
        points = rng.uniform(-0.5, 0.5, (size, 3)).astype(np.float32)
        labels = rng.integers(0, 10, size).astype(np.uint32)
        msg = cloud(points, labels, Header())  # made once: the latency is the transport's
        sent[size] = 0
        for k in range(warmup + count):
            t0 = time.monotonic()
            msg.header.frame_id = "world" if k >= warmup else "warmup"
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 10**9)
            pub.publish(msg)
            sent[size] += k >= warmup
            time.sleep(max(0.0, period - (time.monotonic() - t0)))
    print(json.dumps({"sent": sent}), flush=True)
    for _ in range(10):  # the end, told a few times (best effort)
        pub.publish(cloud(np.zeros((1, 3), np.float32), None, Header(frame_id="end")))
        time.sleep(period)
    time.sleep(DONE_S)  # a publisher gone mid-send loses its last fragments
    node.destroy_node()
    rclpy.shutdown()


def _subscriber(seconds: float) -> None:
    import rclpy
    from sensor_msgs.msg import PointCloud2

    from svip_ros.qos import SENSOR

    rclpy.init()
    node = rclpy.create_node("cloud_latency_sub")
    latencies: dict[int, list[float]] = {size: [] for size in SIZES}
    ended = []

    def heard(msg: PointCloud2) -> None:
        now = time.time_ns()
        if msg.header.frame_id == "end":
            ended.append(now)
        if msg.header.frame_id != "world":
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        latencies.setdefault(msg.width, []).append((now - stamp) / 1e6)

    node.create_subscription(PointCloud2, TOPIC, heard, SENSOR)
    end = time.monotonic() + seconds
    while time.monotonic() < end and not ended:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({"latency_ms": {str(k): v for k, v in latencies.items()}}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


def _last_json(text: str, key: str) -> dict:
    for line in reversed(text.splitlines()):
        if line.startswith("{") and key in line:
            return json.loads(line)[key]
    raise RuntimeError(f"no {key} in the output:\n{text[-2000:]}")


def measure(pub_prefix: list[str], sub_prefix: list[str], env: dict[str, str]) -> dict:
    """One case: {size: (latencies in ms, sent)}, on a free domain of this host (held while
    it runs; svip.launch.domains)."""
    with domains.claim_free_domain() as lease:
        return _measure(pub_prefix, sub_prefix, {**env, "ROS_DOMAIN_ID": str(lease.domain)})


def _measure(pub_prefix: list[str], sub_prefix: list[str], env: dict[str, str]) -> dict:
    env = {**os.environ, **env}
    me = [sys.executable, "-m", "svip_ros.cloud_latency"]
    seconds = 60.0 + len(SIZES) * (WARMUP + COUNT) / RATE_HZ + DONE_S
    sub = subprocess.Popen(
        [*sub_prefix, *me, "sub", "--seconds", str(seconds)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        pub = subprocess.run(
            [*pub_prefix, *me, "pub"], env=env, capture_output=True, text=True, timeout=seconds
        )
        if pub.returncode != 0:
            raise RuntimeError(f"publisher failed: {pub.stdout[-2000:]}{pub.stderr[-2000:]}")
        heard = sub.communicate(timeout=seconds)[0]  # it ends on the publisher's end
    finally:
        if sub.poll() is None:
            sub.kill()
    sent = _last_json(pub.stdout, "sent")
    latency = _last_json(heard, "latency_ms") if '"latency_ms"' in heard else {}
    return {size: (latency.get(str(size), []), sent[str(size)]) for size in SIZES}


def _row(case: str, size: int, latencies: list[float], sent: int) -> str:
    mb = size * 16 / 1e6
    if not latencies:
        return f"{case:44s} {size:7d} pts {mb:5.2f} MB  none arrived (0/{sent})"
    ms = np.asarray(latencies)
    return (
        f"{case:44s} {size:7d} pts {mb:5.2f} MB  median {np.median(ms):7.2f} ms  "
        f"p90 {np.percentile(ms, 90):7.2f} ms  max {ms.max():7.2f} ms  "
        f"arrived {len(ms):2d}/{sent}"
    )


def run() -> None:
    from svip.launch.netns import NetnsLab, why_not

    print(
        f"clouds at {RATE_HZ:.0f} Hz, SENSOR QoS (best effort), {COUNT} of each size after "
        f"{WARMUP} not counted; UDP transport; load average {os.getloadavg()[0]:.1f}"
    )
    problem = why_not()
    if problem is not None:
        print(f"no network namespaces here ({problem}): within this one only")
        for size, (ms, sent) in measure([], [], UDP).items():
            print(_row("one namespace, default buffers", size, ms, sent), flush=True)
        return
    with NetnsLab(["cell", "planner"]) as lab:
        cell, planner = lab.exec_prefix("cell"), lab.exec_prefix("planner")
        peers = {"ROS_STATIC_PEERS": ";".join(h.address for h in lab.hosts.values())}
        cases = (
            ("one namespace, default buffers", cell, cell, UDP),
            ("one namespace, 4 MB socket buffers", cell, cell, LARGE),
            ("across two namespaces, default buffers", cell, planner, {**UDP, **peers}),
            ("across two namespaces, 4 MB socket buffers", cell, planner, {**LARGE, **peers}),
        )
        for case, pub, sub, env in cases:
            for size, (ms, sent) in measure(pub, sub, env).items():
                print(_row(case, size, ms, sent), flush=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="cloud_latency", description=__doc__)
    parser.add_argument("role", choices=("pub", "sub"))
    parser.add_argument("--seconds", type=float, default=60.0, help="sub: how long to listen")
    args = parser.parse_args(argv)
    if args.role == "pub":
        _publisher(COUNT, WARMUP, RATE_HZ)
    else:
        _subscriber(args.seconds)


if __name__ == "__main__":
    main()
