"""Bags as ROS users hold them: a bare .mcap file works like the rosbag2 folder it came from
(read_episode, `svip graph`, `svip segment`, the console's replay), and so does a file that
another tool (here the mcap library itself) wrote with the same topics and no svip metadata."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from recorded_demos import record_demos, svip

from svip.bags import BagError, read_episode
from svip.console.replay import EpisodeReplay


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    demos = record_demos(tmp_path_factory.getbasetemp(), 2)
    return sorted(p for p in demos.iterdir() if (p / "metadata.yaml").is_file())[0]


@pytest.fixture(scope="module")
def bare(folder, tmp_path_factory):
    """The folder's .mcap file alone, copied out of it."""
    (inner,) = folder.glob("*.mcap")
    out = tmp_path_factory.mktemp("bare") / inner.name
    shutil.copy(inner, out)
    return out


@pytest.fixture(scope="module")
def foreign(bare, tmp_path_factory):
    """The same messages rewritten by the mcap library: schemas, channels and messages only,
    no rosbag2 metadata record."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    out = tmp_path_factory.mktemp("foreign") / "recording.mcap"
    with bare.open("rb") as source, out.open("wb") as sink:
        writer = Writer(sink)
        writer.start(profile="ros2", library="another tool")
        schemas, channels = {}, {}
        for schema, channel, message in make_reader(source).iter_messages():
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(
                    schema.name, schema.encoding, schema.data
                )
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id], channel.metadata
                )
            writer.add_message(
                channels[channel.id], message.log_time, message.data, message.publish_time
            )
        writer.finish()
    return out


def same_recording(a, b) -> None:
    np.testing.assert_array_equal(a.qpos, b.qpos)
    np.testing.assert_array_equal(a.times, b.times)
    assert set(a.objects) == set(b.objects)
    for name in a.objects:
        np.testing.assert_array_equal(a.objects[name], b.objects[name])
    assert a.camera.num_frames == b.camera.num_frames and a.clouds.num_frames == b.clouds.num_frames


def test_a_bare_mcap_file_is_the_bag_it_came_from(folder, bare):
    episode, original = read_episode(bare), read_episode(folder)
    same_recording(episode, original)
    assert episode.meta == original.meta  # rosbag2's metadata record inside the file


def test_a_file_another_tool_wrote_reads_like_ours(folder, foreign):
    episode, original = read_episode(foreign), read_episode(folder)
    same_recording(episode, original)
    assert episode.meta.setup == "" and not episode.meta.success  # nothing says otherwise
    assert episode.camera.label_names == original.camera.label_names


def skeleton_of(bag) -> str:
    """What `svip segment BAG --quiet` says of one bag: its operations."""
    first = svip("segment", str(bag), "--quiet").splitlines()[0]
    return first.split(": ", 1)[1]


def test_the_commands_take_a_bare_file(folder, bare, foreign, tmp_path):
    skeleton = skeleton_of(folder)
    assert "insert" in skeleton
    for path in (bare, foreign):
        assert skeleton_of(path) == skeleton
        out = tmp_path / f"{path.stem}.png"
        printed = svip("graph", str(path), "--out", str(out))
        assert out.is_file() and "skeleton:" in printed
    replay = EpisodeReplay.open(foreign)
    assert replay.name == "recording" and len(replay.sequence.events) >= 3


def test_a_damaged_or_foreign_mcap_names_what_is_wrong(bare, tmp_path):
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(bare.read_bytes()[: bare.stat().st_size // 3])
    with pytest.raises(BagError, match=r"truncated\.mcap"):
        read_episode(truncated)
    from mcap.writer import Writer

    other = tmp_path / "other.mcap"
    with other.open("wb") as sink:
        writer = Writer(sink)
        writer.start(profile="ros2", library="another tool")
        schema = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        channel = writer.register_channel("/chatter", "cdr", schema)
        writer.add_message(channel, 1, b"\x00\x01\x00\x00\x01\x00\x00\x00\x00", 1)
        writer.finish()
    with pytest.raises(BagError, match="missing topics"):
        read_episode(other)
