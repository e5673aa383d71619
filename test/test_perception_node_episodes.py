"""The perception node's episode rule, called directly (no executor: the order in which its
topics are taken is what the rule must not depend on): images published before the episode's
token are of the scene before the reset and are dropped, whenever they are taken; a restored
bridge's token (`<token>+<n>`) is the same episode and moves nothing."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from sensor_msgs.msg import Image
from std_msgs.msg import String

pytestmark = pytest.mark.graph


@pytest.fixture
def perception(ros_domain):
    from svip_perception.perception_node import PerceptionNode

    rclpy.init()
    node = PerceptionNode()
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown()


def depth_image() -> Image:
    depth = np.full((4, 6), 500, dtype=np.uint16)
    return Image(height=4, width=6, encoding="16UC1", step=12, data=depth.tobytes())


def sent(ns: int) -> dict:
    return {"source_timestamp": ns, "received_timestamp": ns + 1}


def test_images_published_before_a_new_token_are_dropped_when_taken_after_it(perception):
    perception.on_episode(String(data="a" * 32), sent(1_000))
    perception.on_depth(depth_image(), sent(2_000))  # episode a's frame: kept
    assert perception._depth is not None and perception.stale_frames == 0
    perception.on_episode(String(data="b" * 32), sent(5_000))  # the reset
    assert perception._depth is None  # the evidence and any half pair of the last scene gone
    perception.on_depth(depth_image(), sent(4_000))  # in flight at the reset, taken after it
    perception.on_labels(depth_image(), sent(4_000))
    assert perception._depth is None and perception._labels is None
    assert perception.stale_frames == 2
    perception.on_depth(depth_image(), sent(6_000))  # the new scene's
    assert perception._depth is not None


def test_a_restored_bridges_token_is_the_same_episode(perception):
    perception.on_episode(String(data="c" * 32), sent(1_000))
    perception.on_depth(depth_image(), sent(2_000))
    perception.on_episode(String(data="c" * 32 + "+1"), sent(9_000))  # the bridge came back
    assert perception._depth is not None  # nothing reset
    perception.on_depth(depth_image(), sent(3_000))  # published before its restart: same scene
    assert perception.stale_frames == 0
