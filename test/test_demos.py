"""Recorded demonstrations: a real scripted episode, read back by rosbags as an independent
reader and by the project's reader."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from svip.bags import read_episode, read_index
from svip.bags.types import bag_typestore


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("demos")
    result = subprocess.run(
        [sys.executable, "-m", "svip.cli", "demos", "--n", "1", "--out", str(out), "--jobs", "1"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "scripted success: 1/1 (100%)" in result.stdout
    return out


def test_bag_reads_back_with_rosbags(dataset: Path) -> None:
    (entry,) = read_index(dataset)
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
    (entry,) = read_index(dataset)
    episode = read_episode(dataset / entry.file)
    assert episode.meta.success and episode.num_steps == 400
    assert episode.reward.max() == 4
    seen = ~np.isnan(episode.objects["peg"][:, 0])
    assert seen.sum() == 80  # perceived at the camera rate only
    assert episode.camera.depth.dtype == np.uint16 and episode.camera.depth.shape[0] == 80


def test_existing_episodes_are_kept(dataset: Path) -> None:
    before = read_index(dataset)
    result = subprocess.run(
        [sys.executable, "-m", "svip.cli", "demos", "--n", "1", "--out", str(dataset)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0 and "1 episodes already" in result.stdout
    assert read_index(dataset) == before
