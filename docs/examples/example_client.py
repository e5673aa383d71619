"""What every client example of docs/examples/ does the same way, so that each script keeps
only its own request and reply. Not a script: the examples import it (`from example_client
import ...`; Python puts a script's own folder first on sys.path).

- parser(): the command line: the script's options, then (its parse()) --timeout; the ROS
  arguments (after --ros-args) are left to rclpy.
- ros_node(): rclpy and one node, shut down on the way out.
- call(): a service's reply, or None; send_goal(): an action's result, or None, its feedback
  printed on the way and Ctrl-C cancelling the goal. Both wait for the server, then MATCH_S.
- first_message(): the first message of a topic that a function keeps.
- print_fields(): a reply's fields, one `name: value` a line.
- answered(): the exit status, ANSWERED (0) when the node answered, whatever it answered (the
  reply is printed), NO_ANSWER (1) when no answer came in time.
"""

from __future__ import annotations

import argparse
import array
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import rclpy
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

ANSWERED, NO_ANSWER = 0, 1

# Fast DDS drops a reply when the server has not yet matched the new client's reply reader (it
# waits 100 ms for it): a fresh client waits this long after the server appears before its
# first request or goal.
MATCH_S = 1.0


class Options(argparse.ArgumentParser):
    """An example's command line: add its own options, then parse()."""

    def parse(self, timeout_help: str = "seconds to wait (30)") -> argparse.Namespace:
        """The options, --timeout (s, default 30) added last. The ROS arguments (--ros-args and
        what follows) are left out here: ros_node() hands them to rclpy."""
        self.add_argument("--timeout", type=float, default=30.0, help=timeout_help)
        return self.parse_args(remove_ros_args(sys.argv)[1:])


def parser(description: str) -> Options:
    """The example's command line, its --help starting with description."""
    return Options(description=description)


@contextmanager
def ros_node(name: str) -> Iterator[Node]:
    """rclpy initialised with the command line (its ROS arguments) and a node `name`."""
    rclpy.init(args=sys.argv)
    node = rclpy.create_node(name)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def wait_for_server(ready: Callable[..., bool], what: str, timeout: float) -> bool:
    """ready (a client's wait_for_service or wait_for_server) within timeout, then MATCH_S."""
    if not ready(timeout_sec=timeout):
        print(f"no {what} within {timeout:.0f} s", file=sys.stderr)
        return False
    time.sleep(MATCH_S)  # see MATCH_S: without it the first reply may be lost
    return True


def call(node, srv_type, name: str, request, timeout: float, reply_timeout: float | None = None):
    """The service's reply, or None when it is not there within timeout or does not answer
    within reply_timeout (default: timeout)."""
    client = node.create_client(srv_type, name)
    if not wait_for_server(client.wait_for_service, f"service {name}", timeout):
        return None
    future = client.call_async(request)
    if reply_timeout is None:
        reply_timeout = timeout
    rclpy.spin_until_future_complete(node, future, timeout_sec=reply_timeout)
    if not future.done():
        print(f"no reply from {name} within {reply_timeout:.0f} s", file=sys.stderr)
        return None
    return future.result()


def send_goal(
    node,
    action_type,
    name: str,
    goal,
    timeout: float,
    result_timeout: float,
    feedback: Callable[[object], str],
    refused: str = "the goal was not accepted",
):
    """The action's result, or None when the server is not there within timeout, refuses the
    goal (`refused` is printed) or gives no result within result_timeout. Each feedback message
    is printed as "feedback: " + feedback(message.feedback). Ctrl-C while the goal runs cancels
    it (and waits up to timeout for the result of the cancelled goal)."""
    client = ActionClient(node, action_type, name)
    if not wait_for_server(client.wait_for_server, f"action {name}", timeout):
        return None

    def show(message) -> None:
        print(f"feedback: {feedback(message.feedback)}", flush=True)

    sent = client.send_goal_async(goal, feedback_callback=show)
    rclpy.spin_until_future_complete(node, sent, timeout_sec=timeout)
    if not sent.done() or not sent.result().accepted:
        print(refused, file=sys.stderr)
        return None
    handle = sent.result()
    result = handle.get_result_async()
    try:
        rclpy.spin_until_future_complete(node, result, timeout_sec=result_timeout)
    except KeyboardInterrupt:
        print("cancelling", file=sys.stderr)
        cancel = handle.cancel_goal_async()
        rclpy.spin_until_future_complete(node, cancel, timeout_sec=timeout)
        rclpy.spin_until_future_complete(node, result, timeout_sec=timeout)
    if not result.done():
        print("no result in time", file=sys.stderr)
        return None
    return result.result().result


def first_message(node, msg_type, topic: str, qos, timeout: float, keep=lambda msg: msg):
    """The first keep(msg) that is not None of the messages on topic within timeout, or None."""
    got: list = []

    def receive(msg) -> None:
        kept = keep(msg)
        if kept is not None:
            got.append(kept)

    sub = node.create_subscription(msg_type, topic, receive, qos)
    deadline = time.monotonic() + timeout
    while not got and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_subscription(sub)
    return got[0] if got else None


def print_fields(message, *names: str) -> None:
    """Each field `names` of message as `name: value`, one a line."""
    for name in names:
        value = getattr(message, name)
        if isinstance(value, array.array):  # a numeric sequence field
            value = value.tolist()
        print(f"{name}: {value}")


def answered(reply, show: Callable[[object], None]) -> int:
    """NO_ANSWER when reply is None (no answer in time); else show(reply), and ANSWERED."""
    if reply is None:
        return NO_ANSWER
    show(reply)
    return ANSWERED
