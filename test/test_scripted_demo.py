"""The scripted insertion reaches reward 4 through IK and the checked 50 Hz commands."""

from __future__ import annotations

import numpy as np
import pytest

from svip.cell.env import InsertionCell
from svip.cell.setups import ObjectPose, Setup
from svip.demos.scripted import DemoConfig, run_episode, run_placement, scripted_actions


@pytest.fixture(scope="module")
def cell() -> InsertionCell:
    # Reject mode: every scripted command must respect the position and velocity limits.
    return InsertionCell(on_limit="reject")


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 17, 42])
def test_scripted_insertion_reaches_reward_four(cell: InsertionCell, seed: int) -> None:
    steps = []
    result = run_episode(cell, "id", seed, on_step=lambda s, a, r: steps.append((s, r)))
    assert result.failure == ""
    assert result.success and cell.success
    assert len(result.actions) == DemoConfig.load().episode_steps == 400
    assert cell.step_count == 400
    assert [s for s, _ in steps] == list(range(1, 401))
    # The phases happen in order: grasped and lifted (2) before the peg meets the pin (4).
    first_two = int(np.flatnonzero(result.rewards >= 2)[0])
    assert first_two < result.first_success_step - 1
    assert result.rewards[-1] == 4  # still inserted when the episode ends


def test_actions_are_deterministic_and_start_at_the_start_pose(cell: InsertionCell) -> None:
    placement = cell.reset("id", 5)
    a = scripted_actions(placement, cell.start_command)
    b = scripted_actions(placement, cell.start_command)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (400, 14)
    step = np.abs(a[0] - cell.start_command)
    assert step[[0, 1, 2, 3, 4, 5, 7, 8, 9, 10, 11, 12]].max() < np.pi * 0.02


def test_an_unreachable_placement_fails_with_a_reason(cell: InsertionCell) -> None:
    far = Setup("id", 0, {"peg": ObjectPose(0.15, 0.5), "socket": ObjectPose(-0.15, 1.4)})
    result = run_placement(cell, far, DemoConfig.load())
    assert not result.success
    assert "left" in result.failure and "unreachable" in result.failure


def test_phases_must_be_in_order(tmp_path, monkeypatch) -> None:
    import yaml

    from svip.config import load_yaml

    raw = load_yaml("demos.yaml")
    raw["phases"]["lift"] = 100  # before descend and close
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(raw))
    with pytest.raises(ValueError, match="increasing steps"):
        DemoConfig.load(str(tmp_path / "bad.yaml"))
