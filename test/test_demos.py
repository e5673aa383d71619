"""Recorded demonstrations: a real scripted episode, read back by rosbags as an independent
reader and by the project's reader."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from recorded_demos import RECORDING_OUTPUT, record_demos
from rosbags.highlevel import AnyReader

from svip.bags import read_episode, read_index
from svip.bags.types import bag_typestore


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """The session's `svip demos --n 2` (recorded once for every module that reads
    demonstrations, this one included: a recording of its own cost a whole scripted episode)."""
    out = record_demos(tmp_path_factory.getbasetemp(), 2)
    assert "scripted success: 2/2 (100%)" in RECORDING_OUTPUT[out]
    return out


@pytest.mark.parametrize("index", [0, 1])
def test_bag_reads_back_with_rosbags(dataset: Path, index: int) -> None:
    entries = read_index(dataset)
    assert len(entries) == 2
    entry = entries[index]
    assert entry.success and entry.steps == 400 and entry.setup == "id"
    counts: dict[str, int] = {}
    with AnyReader([dataset / entry.file], default_typestore=bag_typestore()) as reader:
        for connection, _t, raw in reader.messages():
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.topic == "/perception/objects" and counts[connection.topic] == 1:
                msg = reader.deserialize(raw, connection.msgtype)
                assert {o.name for o in msg.objects} >= {"peg", "socket"}
    for topic in ("/clock", "/joint_states", "/command", "/perception/objects"):
        assert counts[topic] == 400, topic
    assert counts["/top/depth/image_raw"] == counts["/top/segmentation/image_raw"] == 80  # 10 Hz
    assert counts["/perception/points"] == 16  # 2 Hz
    assert sum(p.stat().st_size for p in (dataset / entry.file).rglob("*")) < 5e6


def test_episode_holds_what_the_robot_saw(dataset: Path) -> None:
    entry = read_index(dataset)[0]
    episode = read_episode(dataset / entry.file)
    assert episode.meta.success and episode.num_steps == 400
    assert episode.reward.max() == 4
    seen = ~np.isnan(episode.objects["peg"][:, 0])
    assert seen.sum() == 80  # perceived at the camera rate only
    assert episode.camera.depth.dtype == np.uint16 and episode.camera.depth.shape[0] == 80


def test_existing_episodes_are_kept(dataset: Path) -> None:
    before = read_index(dataset)
    result = subprocess.run(
        [sys.executable, "-m", "svip.cli", "demos", "--n", "2", "--out", str(dataset)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0 and "2 episodes already" in result.stdout
    assert read_index(dataset) == before
