"""The scripted handoff succeeds through IK and the checked 50 Hz commands, `svip demos
--task handoff` records it as the insertion's episodes are recorded, and `svip segment` finds
the BiOperation `handoff` in the recording with its observable effect, a grasp change."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from recorded_demos import RECORDING_OUTPUT, SEGMENT_OUTPUT, record_handoff_demos, segmented_handoff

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


def test_each_episode_hands_over_at_its_own_meet_point() -> None:
    """Drawn from the setup's seed within meet_spread: the same placement gives the same point,
    other seeds others, all inside the box; no spread gives `meet` itself (and any box the
    arms cannot follow within their velocity limits is refused by the scripted success test
    above and by `svip demos`)."""
    import dataclasses

    from svip.cell.setups import sample_setup

    cfg = HandoffConfig.load()
    assert np.any(cfg.meet_spread > 0)
    points = []
    for seed in range(20):
        setup = sample_setup("id", seed, task="handoff")
        point = cfg.meet_point(setup)
        assert np.array_equal(point, cfg.meet_point(setup))
        assert np.all(np.abs(point - cfg.meet) <= cfg.meet_spread + 1e-12)
        points.append(point)
    assert len({tuple(p.round(6)) for p in points}) == 20
    fixed = dataclasses.replace(cfg, meet_spread=np.zeros(3))
    assert np.array_equal(fixed.meet_point(setup), cfg.meet)


def test_the_task_names_its_script() -> None:
    assert isinstance(task_script("handoff"), HandoffConfig)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[Path, str]:
    """The session's `svip demos --task handoff --episodes 2` (the folder) and what it printed:
    recorded once for this module and test_train_handoff, which trains on it."""
    out = record_handoff_demos(tmp_path_factory.getbasetemp(), 2)
    return out, RECORDING_OUTPUT[out]


def test_svip_demos_records_a_handoff_bag(recorded: tuple[Path, str]) -> None:
    out, stdout = recorded
    assert "scripted success: 2/2 (100%)" in stdout
    entries = read_index(out)
    assert len(entries) == 2
    steps = HandoffConfig.load().episode_steps
    for entry in entries:
        assert entry.success and entry.setup == "id" and entry.steps == steps
        episode = read_episode(out / entry.file)
        assert episode.meta.success and episode.meta.extra == {"task": "handoff"}
        assert episode.num_steps == steps and episode.reward.max() == 4
        seen = ~np.isnan(episode.objects["cube"][:, 0])
        assert seen.sum() > 0  # perceived at the camera rate
        # the perceived cube ends up high, between the grippers' meet point and the left gripper
        last = episode.objects["cube"][np.flatnonzero(seen)[-1]]
        assert last[2] > 0.2


def test_svip_segment_finds_the_handoff_and_its_grasp_change(tmp_path_factory) -> None:
    """Named as the bag's task declares its skill (tasks.yaml), not scene_graph.yaml's first
    bimanual name (`insert`); its effect is who holds the cube, not a relative pose (one
    object). The session's segmentation of the recording (`svip segment --quiet`, shared with
    test_train_handoff)."""
    from svip.skills.effects import load_effects
    from svip.skills.grasp_effect import GraspChangeEffect

    skills = segmented_handoff(tmp_path_factory.getbasetemp(), 2)
    stdout = SEGMENT_OUTPUT[skills]
    assert "pick(right,cube) transfer(right,cube) handoff(left,right)" in stdout
    assert "effect of handoff: +AtGrasp(left, cube) -AtGrasp(right, cube)" in stdout
    effect = load_effects([skills])["handoff"]
    assert isinstance(effect, GraspChangeEffect)
    assert (effect.obj, effect.added, effect.removed) == ("cube", ("left",), ("right",))
    assert "(:action handoff" in (skills / "domain.pddl").read_text()
