"""QoS profiles: sensor data (best effort, shallow) for clouds and images, reliable for the rest."""

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

SENSOR = qos_profile_sensor_data
RELIABLE = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10
)
# For commands: nothing may be dropped, and a late subscriber must not replay old commands.
COMMAND = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    durability=DurabilityPolicy.VOLATILE,
)
# Latched state (the last scene graph, the last plan): late joiners get the latest message.
LATCHED = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
# A node's sign of life (svip_ros.liveness): a publisher that never publishes; DDS asserts its
# liveliness every fraction of the lease from its own threads (a busy Python node still
# counts), and a reader asking for ALIVE_WATCH hears it lost within ALIVE_WATCH_LEASE_S of
# the process's death or stop.
ALIVE_LEASE_S = 1.0
ALIVE_WATCH_LEASE_S = 2.0


def _alive(lease_s: float) -> QoSProfile:
    return QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        durability=DurabilityPolicy.VOLATILE,
        liveliness=LivelinessPolicy.AUTOMATIC,
        liveliness_lease_duration=Duration(seconds=lease_s),
    )


ALIVE = _alive(ALIVE_LEASE_S)
ALIVE_WATCH = _alive(ALIVE_WATCH_LEASE_S)
