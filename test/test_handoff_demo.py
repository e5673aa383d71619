"""The scripted handoff succeeds through IK and the checked 50 Hz commands, and `svip demos
--task handoff` records it as the insertion's episodes are recorded."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from svip.bags import read_episode, read_index
from svip.cell.env import Cell
from svip.demos.handoff import HandoffConfig
from svip.demos.scripted import run_episode
from svip.demos.scripts import task_script


@pytest.fixture(scope="module")
def cell() -> Cell:
    # Reject mode: every scripted command must respect the position and velocity limits.
    return Cell(on_limit="reject", task="handoff")


@pytest.mark.parametrize(("setup", "seed"), [("id", 7), ("ood", 1)])
def test_scripted_handoff_succeeds(cell: Cell, setup: str, seed: int) -> None:
    result = run_episode(cell, setup, seed)
    assert result.failure == ""
    assert result.success and cell.success
    assert len(result.actions) == HandoffConfig.load().episode_steps
    cube = cell.object_state("cube").position
    assert cube[2] > 0.2  # held up by the left gripper at the end
    left = cell.gripper_centre("left")
    assert np.linalg.norm(cube - left) < 0.05


def test_the_task_names_its_script() -> None:
    assert isinstance(task_script("handoff"), HandoffConfig)


def test_svip_demos_records_a_handoff_bag(tmp_path: Path) -> None:
    out = tmp_path / "handoff"
    command = ["demos", "--task", "handoff", "--episodes", "1", "--out", str(out), "--jobs", "1"]
    result = subprocess.run(
        [sys.executable, "-m", "svip.cli", *command],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "scripted success: 1/1 (100%)" in result.stdout
    (entry,) = read_index(out)
    steps = HandoffConfig.load().episode_steps
    assert entry.success and entry.setup == "id" and entry.steps == steps
    episode = read_episode(out / entry.file)
    assert episode.meta.success and episode.meta.extra == {"task": "handoff"}
    assert episode.num_steps == steps and episode.reward.max() == 4
    seen = ~np.isnan(episode.objects["cube"][:, 0])
    assert seen.sum() > 0  # perceived at the camera rate
    # the perceived cube ends up high, between the grippers' meet point and the left gripper
    last = episode.objects["cube"][np.flatnonzero(seen)[-1]]
    assert last[2] > 0.2
