"""Subscriptions read when their owner needs them, not when a message comes: a node of their
own, `<owner>_on_demand`, that no executor spins.

Why: a Python subscriber of the 50 Hz joint states costs a few per cent of a core however
little its callback does (the executor's wake-up, the message's conversion to Python), four
of them a fifth of a core in the idle graph, while perception reads the joints once a frame,
the planner at a step's start and end and the policy runner once a control step. The DDS
reader still receives every message (Fast DDS's own threads, in C++) and keeps the newest
`depth` of them; `take()` hands them over, oldest first, in the owner's thread, and nothing
runs in Python in between. The rule: a value read on demand is the newest the reader holds
when it is read, never older than one that came before the read.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile


@dataclass(frozen=True)
class Taken:
    """A message and when it came: `received` is time.monotonic()'s clock (the reader's
    reception stamp, wall clock, brought onto the monotonic one when taken)."""

    msg: Any
    received: float


class OnDemand:
    def __init__(self, owner: Node) -> None:
        # no parameter services and not the command line's arguments (its `-r __node:=<owner>`
        # would give it the owner's name), as svip_ros.input_node's node
        self.node = rclpy.create_node(
            f"{owner.get_name()}_on_demand",
            namespace=owner.get_namespace(),
            context=owner.context,
            start_parameter_services=False,
            use_global_arguments=False,
        )

    def subscribe(self, msg_type, topic: str, qos: QoSProfile, depth: int = 1) -> Reader:
        """A reader of `topic` keeping the newest `depth` messages (the publisher's QoS
        otherwise: `qos`'s reliability and durability)."""
        if depth < 1:
            raise ValueError(f"{topic}: depth must be >= 1, got {depth}")
        profile = QoSProfile(
            reliability=qos.reliability, durability=qos.durability, history=qos.history, depth=depth
        )
        # the callback never runs: no executor takes this node's messages
        sub = self.node.create_subscription(msg_type, topic, lambda _msg: None, profile)
        return Reader(sub, topic)

    def close(self) -> None:
        self.node.destroy_node()


class Reader:
    def __init__(self, subscription, topic: str) -> None:
        self.subscription = subscription
        self.topic = topic
        self._lock = threading.Lock()  # take() may be called from several of the owner's threads

    def take(self) -> list[Taken]:
        """Every message the reader holds, oldest first (at most its depth); [] if none came
        since the last take."""
        sub = self.subscription
        out = []
        with self._lock, sub.handle:
            while True:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                msg, info = taken
                out.append(Taken(msg, _monotonic_of(info.get("received_timestamp"))))
        return out


def _monotonic_of(wall_ns: int | None) -> float:
    """A wall-clock stamp (ns since the epoch) on time.monotonic()'s clock; now if unknown."""
    now = time.monotonic()
    if not wall_ns:
        return now
    return min(now, now - (time.time_ns() - wall_ns) * 1e-9)


__all__ = ["OnDemand", "Reader", "Taken"]
