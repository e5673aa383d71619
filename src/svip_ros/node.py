"""Node start-up and the guards that keep a node serving through bad input."""

from __future__ import annotations

import functools
import sys
import traceback
from collections.abc import Callable
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import (
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node


def declare(node: Node, name: str, default: Any, description: str) -> Any:
    """Declare a parameter with a description and return its value."""
    descriptor = ParameterDescriptor(description=description)
    return node.declare_parameter(name, default, descriptor).value


def guarded(node: Node, what: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Wrap a subscription callback so that an exception is logged and the node keeps running."""

    def wrap(callback: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(callback)
        def safe(*args: Any, **kwargs: Any) -> Any:
            try:
                return callback(*args, **kwargs)
            except ValueError as exc:
                node.get_logger().error(f"{what}: rejected: {exc}")
            except Exception:  # a bug must not take the node down; it is logged in full
                node.get_logger().error(f"{what}: internal error:\n{traceback.format_exc()}")
            return None

        return safe

    return wrap


def guarded_service(
    node: Node, what: str
) -> Callable[[Callable[[Any, Any], Any]], Callable[[Any, Any], Any]]:
    """Wrap a service callback: a ValueError becomes success=False with its message."""

    def wrap(callback: Callable[[Any, Any], Any]) -> Callable[[Any, Any], Any]:
        @functools.wraps(callback)
        def safe(request: Any, response: Any) -> Any:
            try:
                return callback(request, response)
            except ValueError as exc:
                node.get_logger().warning(f"{what}: bad request: {exc}")
                response.success = False
                response.message = f"bad request: {exc}"
            except Exception as exc:
                node.get_logger().error(f"{what}: internal error:\n{traceback.format_exc()}")
                response.success = False
                response.message = f"internal error: {type(exc).__name__}: {exc}"
            return response

        return safe

    return wrap


def serve_main(body: Callable[[], None], cleanup: Callable[[], None]) -> int:
    """A node process's main: `body` runs until Ctrl-C/SIGTERM (exit 0); a ValueError (bad
    parameters or configuration) is printed and exits 2; `cleanup` runs either way, in the
    order of shutdown the node needs."""
    try:
        body()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        cleanup()
    return 0


def run(make_node: Callable[[], Node], threads: int = 2) -> int:
    """rclpy.init from sys.argv (so --ros-args work), spin until Ctrl-C/SIGTERM, shut down."""
    rclpy.init(args=sys.argv)
    made: list[Node] = []

    def body() -> None:
        made.append(make_node())
        executor = (
            SingleThreadedExecutor() if threads == 1 else MultiThreadedExecutor(num_threads=threads)
        )
        executor.add_node(made[0])
        executor.spin()

    def cleanup() -> None:
        for node in made:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()

    return serve_main(body, cleanup)
