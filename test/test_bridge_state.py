"""The bridge's saved cell state (svip.cell.bridge_state): a restored cell goes on exactly as the
one that saved it; a file that cannot be used is an error naming it; a stale state or another
task's is not restored."""

from __future__ import annotations

import json

import numpy as np
import pytest

from svip.cell.bridge import CellBridge
from svip.cell.bridge_state import BridgeState, StateFile, unusable
from svip.control import JointTrajectory
from svip.files import FileError


def saved(bridge: CellBridge, written_at: float = 0.0) -> BridgeState:
    return BridgeState(
        task=bridge.cell.task.name,
        setup=bridge.setup.name,
        seed=bridge.seed,
        episode="e",
        life=0,
        time=bridge.cell.time,
        physics=bridge.cell.physics_state(),
        record=bridge.cell.episode_record(),
        written_at=written_at,
    )


def test_a_restored_cell_goes_on_as_the_one_that_saved_it(tmp_path):
    bridge = CellBridge("xyh-ood", 7002)
    start = bridge.cell.arm_qpos("left")
    away = start + np.array([0.3, -0.2, 0.2, 0.0, 0.1, 0.0])
    bridge.submit_trajectory("left", JointTrajectory([0.0, 1.0], [start, away]))
    for _ in range(30):  # mid-trajectory: the arm moving
        bridge.step()
    states = StateFile(tmp_path)
    states.write(saved(bridge))
    states.close()
    state = StateFile(tmp_path).read()
    other = CellBridge("id", 0)
    other.restore(state.setup, state.seed, state.physics, state.record, advance_steps=6)
    assert other.seed == 7002 and other.cell.step_count == bridge.cell.step_count + 6
    assert other.cell.time == pytest.approx(bridge.cell.time + 6 * 0.02)
    assert np.array_equal(other.cell.data.qvel, bridge.cell.data.qvel)
    assert np.array_equal(other.cell.command, bridge.cell.command)
    # both hold the last applied command (the restored one runs no trajectory): the same motion
    for _ in range(20):
        other.step()
        bridge.cell.step(bridge.cell.command)
    assert np.abs(other.cell.data.qpos - bridge.cell.data.qpos).max() < 1e-12
    assert np.abs(other.joint_positions()[:6] - start).max() > 0.05  # not the start pose


def test_unusable_states_are_named(tmp_path):
    bridge = CellBridge("id", 0)
    state = saved(bridge, written_at=1000.0)
    assert unusable(state, "insertion", 30.0, now=1010.0) == ""
    assert "written 40 s ago" in unusable(state, "insertion", 30.0, now=1040.0)
    assert "task 'insertion'" in unusable(state, "handoff", 30.0, now=1010.0)
    states = StateFile(tmp_path)
    assert states.read() is None
    states.path.write_text('{"physics": [1, 2')
    with pytest.raises(FileError, match=r"cell_state\.json.*truncated"):
        states.read()
    states.path.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(FileError, match="not a bridge state"):
        states.read()
    document = state.document()
    document["physics"][3] = "nan"
    states.path.write_text(json.dumps(document))
    with pytest.raises(FileError, match=r"bad value|not finite"):
        states.read()
    with pytest.raises(ValueError, match="physics state of 3 numbers"):
        bridge.restore("id", 0, np.zeros(3), state.record)
