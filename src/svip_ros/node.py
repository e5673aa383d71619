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


def run(make_node: Callable[[], Node], threads: int = 2) -> int:
    """rclpy.init from sys.argv (so --ros-args work), spin until Ctrl-C/SIGTERM, shut down."""
    rclpy.init(args=sys.argv)
    node = None
    try:
        node = make_node()
        executor = (
            SingleThreadedExecutor() if threads == 1 else MultiThreadedExecutor(num_threads=threads)
        )
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:  # bad parameters or configuration: say what, exit non-zero
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
