"""svip_ros.actions.LockedActionClient: with the executor in another thread, every goal's
acceptance, feedback and result reach the caller (rclpy's
own client can drop an answer that arrives before it recorded the request, ros2/rclpy#1123: a
window too narrow to hit on purpose here; this checks that the lock loses nothing else)."""

from __future__ import annotations

import threading

import pytest
from conftest import prove_answers, wait_for

from svip_msgs.action import WaitForSubgoal

pytestmark = [pytest.mark.graph]


def test_every_goal_is_answered_with_the_executor_in_another_thread(ros_node) -> None:
    from rclpy.action import ActionServer
    from rclpy.callback_groups import ReentrantCallbackGroup

    from svip_ros.actions import LockedActionClient

    def execute(handle):
        handle.publish_feedback(WaitForSubgoal.Feedback(sequence=7, remaining_s=0.0))
        handle.succeed()
        return WaitForSubgoal.Result(success=True, message=handle.request.condition)

    server = ActionServer(  # noqa: F841 (kept alive by the node)
        ros_node, WaitForSubgoal, "locked_client_test", execute,
        callback_group=ReentrantCallbackGroup(),
    )  # fmt: skip
    client = LockedActionClient(ros_node, WaitForSubgoal, "locked_client_test")
    assert client.wait_for_server(timeout_sec=30.0)
    lock = threading.Lock()
    feedback: list[int] = []

    def on_feedback(message) -> None:
        with lock:
            feedback.append(message.feedback.sequence)

    # answers come, and the feedback topic is there too (discovered apart from the services)
    prove_answers(ros_node, client, "locked_client_test", WaitForSubgoal.Goal(condition="probe"))
    answer_all(client, on_feedback)
    assert feedback and set(feedback) == {7}  # a feedback may lose the race to its result


def answer_all(client, on_feedback, goals: int = 40) -> None:
    """Goals one after another, each accepted and answered within 10 s."""
    for k in range(goals):
        sent = client.send_goal_async(WaitForSubgoal.Goal(condition=f"g{k}"), on_feedback)
        handle = wait_for(lambda s=sent: s.result() if s.done() else None, 10, f"goal {k} accepted")
        assert handle.accepted
        result = handle.get_result_async()
        wait_for(result.done, 10, f"goal {k}'s result")
        assert result.result().result.message == f"g{k}"
