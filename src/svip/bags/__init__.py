"""Demonstration episodes as rosbag2 (mcap) files, written and read without ROS."""

from svip.bags.episode import (
    CameraFrames,
    CloudFrames,
    Episode,
    EpisodeMeta,
    EpisodeStep,
    GripperSample,
    ObjectSample,
)
from svip.bags.index import (
    DatasetIndexError,
    IndexEntry,
    index_entry,
    read_index,
    write_index,
)
from svip.bags.reader import BagError, read_episode
from svip.bags.settings import RecordingConfig
from svip.bags.writer import EpisodeWriter

__all__ = [
    "BagError",
    "CameraFrames",
    "CloudFrames",
    "DatasetIndexError",
    "Episode",
    "EpisodeMeta",
    "EpisodeStep",
    "EpisodeWriter",
    "GripperSample",
    "IndexEntry",
    "ObjectSample",
    "RecordingConfig",
    "index_entry",
    "read_episode",
    "read_index",
    "write_index",
]
