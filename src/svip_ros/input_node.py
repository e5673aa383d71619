"""A node's high-rate subscriptions (joint states at 50 Hz, camera-rate clouds) on a node of
their own, `<owner>_inputs`, spun by a single-threaded executor on a thread of its own.

Why: rclpy's executors rebuild their wait set in Python over every entity of their nodes at
each wake-up, and a multi-threaded one hands each callback to a thread pool besides. A node
with services, actions, clients and four executor threads (the planner, the policy runner)
spent a fifth of a core idle only waking up for its 50 Hz inputs; a node that holds nothing
but the subscriptions wakes up for a small fraction of that. Its callbacks run on its thread:
what they share with the owner's callbacks must be locked.
"""

from __future__ import annotations

import contextlib
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


class InputNode:
    def __init__(self, owner: Node) -> None:
        context = owner.context
        # no parameter services: they would be woken for as well, and it has no parameters; not
        # the command line's arguments: its `-r __node:=<owner>` would give it the owner's name
        self.node = rclpy.create_node(
            f"{owner.get_name()}_inputs",
            namespace=owner.get_namespace(),
            context=context,
            start_parameter_services=False,
            use_global_arguments=False,
        )
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(
            target=self._spin, name=f"{owner.get_name()}_inputs", daemon=True
        )
        self._thread.start()

    def _spin(self) -> None:
        # ends when the process shuts down (the owner's executor reports it) or on close()
        with contextlib.suppress(KeyboardInterrupt, ExternalShutdownException):
            self._executor.spin()

    def create_subscription(self, *args, **kwargs):
        return self.node.create_subscription(*args, **kwargs)

    def close(self) -> None:
        self._executor.shutdown(timeout_sec=1.0)
        self._thread.join(timeout=5.0)
        self.node.destroy_node()


__all__ = ["InputNode"]
