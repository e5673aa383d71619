"""Whether a node is alive, as another node sees it within seconds of its death.

ROS's graph (node names, a service's servers) keeps a SIGKILLed node for its DDS participant's
lease (Fast DDS: 20 s), and a node the launcher restarts within that time is never seen
gone. So a node announces itself (`announce_alive`: `~/alive`, a publisher of QoS ALIVE that
never publishes, its liveliness asserted by DDS) and a watcher (`PeerWatch`) subscribes to
`/<peer>/alive` with ALIVE_WATCH: a peer is up while one of its writers is alive, lost within
ALIVE_WATCH_LEASE_S (2 s) of its death (or of its process being stopped), and up again when
its restarted process announces itself.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from std_msgs.msg import Empty

from svip_ros.qos import ALIVE, ALIVE_WATCH

UNSEEN, UP, LOST = "not seen yet", "up", "lost"


def announce_alive(node: Node):
    """`~/alive`: what PeerWatch watches (made once the node serves)."""
    return node.create_publisher(Empty, "~/alive", ALIVE)


class PeerWatch:
    """The state of each of `peers` (node names): UNSEEN, UP or LOST, and since when
    (time.time()); `on_change(peer, state)` is called from the node's executor on each change."""

    def __init__(
        self, node: Node, peers: tuple[str, ...], on_change: Callable[[str, str], None]
    ) -> None:
        self._lock = threading.Lock()
        self._states = {peer: (UNSEEN, time.time()) for peer in peers}
        self._on_change = on_change
        for peer in peers:
            events = SubscriptionEventCallbacks(
                liveliness=lambda info, peer=peer: self._liveliness(peer, info.alive_count)
            )
            node.create_subscription(
                Empty, f"/{peer}/alive", lambda _msg: None, ALIVE_WATCH, event_callbacks=events
            )

    def _liveliness(self, peer: str, alive_count: int) -> None:
        with self._lock:
            before = self._states[peer][0]
            state = UP if alive_count > 0 else (LOST if before != UNSEEN else UNSEEN)
            if state == before:
                return
            self._states[peer] = (state, time.time())
        self._on_change(peer, state)

    def state(self, peer: str) -> tuple[str, float]:
        with self._lock:
            return self._states[peer]

    def summary(self) -> str:
        """'planner up, ...': each peer's state, a lost one with the time it was lost."""
        with self._lock:
            states = dict(self._states)
        parts = []
        for peer, (state, since) in states.items():
            when = f" since {time.strftime('%H:%M:%S', time.localtime(since))}"
            parts.append(f"{peer} {state}{when if state == LOST else ''}")
        return ", ".join(parts)
