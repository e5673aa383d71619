"""Message conversions: round trips and clear errors for malformed messages."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import Pose
from sensor_msgs.msg import JointState, PointCloud2

from svip_ros import conversions as conv


def test_cloud_round_trip_keeps_points_and_labels() -> None:
    rng = np.random.default_rng(0)
    points = rng.normal(size=(1000, 3)).astype(np.float32)
    labels = rng.integers(0, 7, 1000)
    msg = conv.cloud(points, labels, conv.header(2.5, "world"))
    back, back_labels = conv.from_cloud(msg)
    np.testing.assert_allclose(back, points, atol=1e-6)
    np.testing.assert_array_equal(back_labels, labels)
    assert msg.header.stamp.sec == 2 and msg.header.stamp.nanosec == 500_000_000


def test_cloud_drops_nan_points() -> None:
    points = np.array([[0, 0, 0], [np.nan, 1, 1], [1, 2, 3]], np.float32)
    back, labels = conv.from_cloud(conv.cloud(points, None, conv.header(0)))
    assert back.shape == (2, 3) and labels.shape == (2,)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda m: setattr(m, "data", bytes(m.data)[:-3]), "bytes"),
        (lambda m: setattr(m, "fields", m.fields[1:]), "field 'x'"),
        (lambda m: setattr(m, "is_bigendian", True), "big-endian"),
    ],
)
def test_malformed_cloud_gives_clear_error(mutate, message) -> None:
    msg = conv.cloud(np.zeros((4, 3)), None, conv.header(0))
    mutate(msg)
    with pytest.raises(ValueError, match=message):
        conv.from_cloud(msg)


def test_each_cloud_has_fields_of_its_own() -> None:
    """A field edited in one cloud (a test making a malformed one) is not every cloud's."""
    first = conv.cloud(np.zeros((2, 3)), None, conv.header(0))
    first.fields[0].datatype = 8  # FLOAT64
    second = conv.cloud(np.zeros((2, 3)), None, conv.header(0))
    assert conv.from_cloud(second)[0].shape == (2, 3)


def test_frames_are_checked() -> None:
    conv.check_frame(conv.header(0), "world", "perception/points")
    with pytest.raises(ValueError, match="perception/points: in frame 'map', expected 'world'"):
        conv.check_frame(conv.header(0, "map"), "world", "perception/points")


def test_empty_cloud_is_empty_not_an_error() -> None:
    points, _labels = conv.from_cloud(
        PointCloud2(fields=conv.cloud(np.zeros((0, 3)), None, conv.header(0)).fields, point_step=16)
    )
    assert points.shape == (0, 3)


def test_pose_and_joint_state_validation() -> None:
    _, q = conv.from_pose(conv.pose([1, 2, 3], [2, 0, 0, 0]))
    np.testing.assert_allclose(q, [1, 0, 0, 0])
    bad = Pose()
    bad.orientation.w = 0.0
    with pytest.raises(ValueError, match="zero quaternion"):
        conv.from_pose(bad)
    with pytest.raises(ValueError, match="NaN"):
        conv.pose([math.nan, 0, 0])
    msg = JointState(name=["b", "a"], position=[2.0, 1.0])
    np.testing.assert_allclose(conv.from_joint_state(msg, ["a", "b"]), [1.0, 2.0])
    with pytest.raises(ValueError, match="missing joints"):
        conv.from_joint_state(msg, ["a", "c"])
    with pytest.raises(ValueError, match="names but"):
        conv.from_joint_state(JointState(name=["a"], position=[]), ["a"])


def test_image_round_trip_and_errors() -> None:
    depth = np.arange(12, dtype=np.float32).reshape(3, 4)
    msg = conv.image(depth, "32FC1", conv.header(0))
    np.testing.assert_array_equal(conv.from_image(msg), depth)
    msg.data = bytes(msg.data)[:-1]
    with pytest.raises(ValueError, match="do not fit"):
        conv.from_image(msg)
    with pytest.raises(ValueError, match="encoding"):
        conv.image(depth, "rgb8", conv.header(0))
