"""An action client whose answers cannot be lost to the executor thread.

rclpy's ActionClient (Jazzy 7.1) sends a goal, cancel or result request first and only then
records the future (and the feedback callback) that the answer will complete. When the
executor runs in another thread, as it does in every node and test here, the answer can be
taken and dispatched in between: it is dropped as "unexpected", the future never completes and
the caller waits out its timeout (ros2/rclpy#1123, seen in this project's graph tests as a goal
never accepted). Every action client in the project is this one.
"""

from __future__ import annotations

import threading

from rclpy.action import ActionClient


class LockedActionClient(ActionClient):
    """An rclpy ActionClient whose requests are sent and recorded under one lock, and whose
    answers are dispatched only after any request in flight has been recorded."""

    def __init__(self, *args, **kwargs) -> None:
        self._record_lock = threading.Lock()
        super().__init__(*args, **kwargs)

    def send_goal_async(self, goal, feedback_callback=None, goal_uuid=None):
        with self._record_lock:
            return super().send_goal_async(goal, feedback_callback, goal_uuid)

    def _cancel_goal_async(self, goal_handle):
        with self._record_lock:
            return super()._cancel_goal_async(goal_handle)

    def _get_result_async(self, goal_handle):
        with self._record_lock:
            return super()._get_result_async(goal_handle)

    async def execute(self, taken_data):
        # An answer was taken after its request went out, so the request's sender holds the
        # lock or has released it with its future recorded; waiting for the lock suffices.
        # It is not held while user callbacks (feedback) run, so they may send requests.
        with self._record_lock:
            pass
        return await super().execute(taken_data)
