"""The cell's tasks as data (config/tasks.yaml, svip.cell.tasks) and the handoff's setups."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from svip.cell.env import Cell
from svip.cell.kinematics import is_reachable, top_down_rotation
from svip.cell.objects import object_registry
from svip.cell.reward import REWARDS
from svip.cell.setups import sample_setup, setup_names, setups_config
from svip.cell.tasks import TaskRegistry, load_task_registry, task_registry, task_spec
from svip.config import ConfigError, config_path
from svip.demos.handoff import HandoffConfig, cube_grasp_yaws
from svip.demos.scripts import SCRIPTS


def test_the_registry_reads_the_project_tasks() -> None:
    tasks = task_registry()
    assert tasks.names == ("insertion", "handoff", "combined", "clearance")
    assert tasks.default.name == "insertion" and task_spec().name == "insertion"
    handoff = tasks["handoff"]
    assert handoff.mjcf == "bimanual_viperx_transfer_cube.xml"
    assert handoff.objects == ("cube",) and handoff.reward == "transfer"
    assert (handoff.skill, tasks["insertion"].skill) == ("handoff", "insert")
    assert (handoff.demo.script, handoff.demo.out) == ("handoff", "data/demos/handoff")
    assert tasks["insertion"].mjcf == "bimanual_viperx_insertion.xml"
    combined = tasks["combined"]
    assert combined.skills == ("insert", "handoff") and combined.demo is None
    assert combined.rule("handoff").objects == ("cube",) and combined.fixtures == ("bin",)
    with pytest.raises(ValueError, match="judges no DoneBiOp 'stack'"):
        combined.rule("stack")


def test_the_combined_scene_has_both_skills_objects_and_the_bin() -> None:
    """The cube the Transfer Cube MJCF has is added to the insertion's scene as declared once
    (objects.yaml `added:`), the bin is a fixture there; each judged skill has its rule, and
    neither holds at the start."""
    cell = Cell(task="combined", on_limit="clip")
    placement = cell.reset("multiple-instructions", 0)
    assert set(placement.objects) == {"peg", "socket", "cube"}
    assert set(cell.object_names) == {"peg", "socket", "cube"} and "bin" in cell.variant.objects
    assert set(cell.skill_rewards) == {"insert", "handoff"}
    for _ in range(25):
        cell.step(cell.command)
    cube = cell.object_state("cube").position
    assert np.allclose(cube[:2], [placement.pose("cube").x, placement.pose("cube").y], atol=1e-3)
    assert abs(cube[2] - 0.02) < 2e-3  # at rest on the table, as in its own MJCF
    assert not cell.skill_done("handoff") and not cell.skill_done("insert")
    with pytest.raises(ValueError, match="judges no DoneBiOp"):
        cell.skill_done("stack")
    # the handoff's own scene keeps its own cube (not a second one)
    handoff = Cell(task="handoff")
    handoff.reset("id", 0)
    assert "cube" not in handoff.variant.objects and "cube" in handoff.object_names


def test_an_unknown_task_names_the_known_ones() -> None:
    with pytest.raises(KeyError, match="insertion, handoff"):
        task_spec("stack")


@pytest.mark.parametrize("name", ["insertion", "handoff", "combined"])
def test_every_task_refers_to_what_the_code_and_data_provide(name: str) -> None:
    task = task_spec(name)
    objects = object_registry()
    assert all(o in objects for o in task.objects)
    assert all(r.reward in REWARDS for r in task.rules)
    if task.demo is not None:
        assert task.demo.script in SCRIPTS and config_path(task.demo.config).is_file()
        assert "id" in setup_names(name)  # `id` exists for every demonstrated task
    for setup, cfg in setups_config(name)["setups"].items():
        assert set(cfg["objects"]) <= set(task.objects), setup


def test_a_bad_declaration_is_rejected(tmp_path: Path) -> None:
    raw = yaml.safe_load(config_path("tasks.yaml").read_text())
    raw["handoff"]["colour"] = "red"
    path = tmp_path / "tasks.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match="unknown keys"):
        load_task_registry(str(path))
    del raw["handoff"]["colour"], raw["handoff"]["reward"]
    with pytest.raises(ConfigError, match="missing key 'reward'"):
        TaskRegistry.from_mapping(raw)


def test_setup_names_are_per_task() -> None:
    assert setup_names("handoff") == ("id", "ood", "tilted")
    assert "ood" not in setup_names("insertion")
    with pytest.raises(ValueError, match=r"task 'insertion'.*valid setups: id, xy-ood"):
        sample_setup("ood", 0, task="insertion")
    placement = sample_setup("id", 0, "demonstrations", "handoff")
    assert placement.task == "handoff" and set(placement.objects) == {"cube"}


def test_handoff_id_is_acts_sampler_and_ood_spans_more() -> None:
    id_poses = [sample_setup("id", s, "demonstrations", "handoff").pose("cube") for s in range(200)]
    assert all(0.0 <= p.x <= 0.2 and 0.4 <= p.y <= 0.6 and p.yaw == 0.0 for p in id_poses)
    ood = [sample_setup("ood", s, "evaluation", "handoff").pose("cube") for s in range(200)]
    assert all(0.0 <= p.x <= 0.35 and 0.25 <= p.y <= 0.75 for p in ood)
    assert max(abs(p.yaw) for p in ood) > 3.0 and min(p.y for p in ood) < 0.3


def test_every_ood_cube_has_a_top_grasp_the_right_arm_reaches() -> None:
    """The script's grasp (straight down, across the cube's faces) and the pose above it, for
    50 placements of each stream (the setup's box was checked on 500 of each)."""
    cfg = HandoffConfig.load()
    for stream in ("demonstrations", "evaluation"):
        for seed in range(50):
            cube = sample_setup("ood", seed, stream, "handoff").pose("cube")
            rotation = top_down_rotation(cube_grasp_yaws(cube.yaw, cfg.give.natural_yaw)[0])
            for z in (cfg.give.grasp_height, cfg.give.grasp_height + cfg.give.approach_height):
                assert is_reachable("right", np.array([cube.x, cube.y, z]), rotation), (
                    stream,
                    seed,
                )


def test_the_handoff_cell_runs_the_cube_scene() -> None:
    cell = Cell(task="handoff")
    placement = cell.reset("id", 3, stream="demonstrations")
    assert cell.object_names == ("cube",)
    state = cell.object_state("cube")
    pose = placement.pose("cube")
    np.testing.assert_allclose(state.position, [pose.x, pose.y, 0.02])
    assert cell.reward() == 0
    with pytest.raises(ValueError, match="task 'insertion'"):
        cell.reset_to(sample_setup("id", 3))
    assert math.isclose(cell.cfg.objects["cube"].rest_z, 0.02)
