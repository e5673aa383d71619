"""Teaching by teleoperation on the real MuJoCo cell: key presses move a gripper in Cartesian
steps through IK and the cell's limit checks, `svip teleop` records the episode as `svip demos`
records a scripted one (from a key script, and from a terminal), the bag reads back with the
commands the presses made, and `svip segment` finds the handoff in a typed teleoperated
handoff as it does in the scripted ones."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import svip_main
from recorded_demos import ROOT, run_svip

from svip.action_layout import ARM_JOINTS, GRIPPER
from svip.bags import read_episode, read_index
from svip.cell.env import Cell
from svip.cell.kinematics import gripper_poses
from svip.config import ConfigError
from svip.teleop.keys import KeyMap, format_key_script, parse_key_script
from svip.teleop.session import TeleopSession
from svip.teleop.settings import TeleopSettings


def svip(*args: str) -> subprocess.CompletedProcess:
    return run_svip(*args, timeout=600)


@pytest.fixture(scope="module")
def settings() -> TeleopSettings:
    return TeleopSettings.load()


@pytest.fixture(scope="module")
def cell() -> Cell:
    return Cell(on_limit="reject", task="handoff")


def test_key_scripts_parse_runs_and_fine_steps_and_name_what_is_wrong(settings) -> None:
    keys = settings.keys
    assert parse_key_script("2 f*3  # down\nF c\n", keys) == ["2", "f", "f", "f", "F", "c"]
    assert keys["F"].fine and not keys["f"].fine and keys["F"].axis == "z"
    presses = ["2", "w", "w", "W", ".", "."]
    assert parse_key_script(format_key_script(presses, ["a note"]), keys) == presses
    with pytest.raises(ValueError, match=r"line 2: 'x' is not a key"):
        parse_key_script("w\nx\n", keys)
    with pytest.raises(ValueError, match=r"line 1: 'ww' is not KEY or KEY\*N"):
        parse_key_script("ww", keys)
    with pytest.raises(ValueError, match="N must be >= 1"):
        parse_key_script("w*0", keys)
    with pytest.raises(ConfigError, match="'W' is 'w''s fine step"):
        KeyMap({"w": {"move": "x", "sign": 1}, "W": {"wait": True}}, "keys")
    with pytest.raises(ConfigError, match="gripper takes one of"):
        KeyMap({"c": {"gripper": "squeeze"}}, "keys")


def test_a_press_moves_the_selected_gripper_by_one_step_through_ik(cell, settings) -> None:
    cell.reset("id", 0, stream="demonstrations")
    session = TeleopSession(cell, settings)
    start = gripper_poses(cell.command)["right"]
    left_command = cell.command[ARM_JOINTS["left"]]
    for key in ["2", "f", "f", "F", "w"]:
        assert session.press(key).refused == ""
    session.settle()
    want = np.array([settings.step_m, 0.0, -(2 * settings.step_m + settings.fine_step_m)])
    commanded = gripper_poses(cell.command)["right"]
    assert np.allclose(commanded.position - start.position, want, atol=1e-3)  # IK's tolerance
    assert np.allclose(commanded.rotation, start.rotation, atol=1e-2)
    # the arm follows under gravity within a few millimetres
    measured = gripper_poses(cell.qpos())["right"].position
    assert np.allclose(measured - start.position, want, atol=6e-3), measured - start.position
    # the other arm was not driven
    assert np.array_equal(cell.command[ARM_JOINTS["left"]], left_command)
    # a selection, then the left gripper closes over gripper_ticks
    assert session.press("1").ticks == 0
    closing = session.press("c")
    assert closing.ticks == settings.gripper_ticks and cell.command[GRIPPER["left"]] == 0.0


def test_a_press_out_of_reach_is_refused_and_moves_nothing(cell, settings) -> None:
    cell.reset("id", 0, stream="demonstrations")
    far = dataclasses.replace(settings, step_m=1.0)  # one press: a metre up
    session = TeleopSession(cell, far)
    before, steps = cell.command, cell.step_count
    outcome = session.press("r")
    assert "cannot reach" in outcome.refused and outcome.ticks == 0
    assert cell.step_count == steps and np.array_equal(cell.command, before)
    assert session.refusals == [outcome]


def test_commands_pass_the_cells_velocity_check(cell, settings) -> None:
    """The cell checks every tick as it checks every command: with the operator's own speed
    check taken out (its velocity limits made huge), a fast turn in a single tick is rejected
    by the cell and the arms hold the last applied command."""
    cell.reset("id", 0, stream="demonstrations")
    fast = dataclasses.replace(settings, step_rad=np.radians(8), ticks_per_press=1, max_ticks=1)
    session = TeleopSession(cell, fast)
    session.operator.step_limit = np.full(6, 100.0)
    before = cell.command
    outcome = session.press("i")
    assert "the cell rejected it" in outcome.refused and "velocity limit" in outcome.refused
    assert np.array_equal(cell.command, before)
    # the operator's own check refuses the same press before anything is sent
    session.operator.step_limit = TeleopSession(cell, settings).operator.step_limit
    assert "ticks" in session.press("i").refused


def test_svip_teleop_records_a_key_script_as_a_bag_that_reads_back(tmp_path, settings) -> None:
    script = tmp_path / "down_and_close.keys"
    script.write_text("# the right gripper down 3 cm, then it closes\n2 f*3 c .\n")
    out = tmp_path / "teleop"
    result = svip(
        "teleop", "--task", "handoff", "--seed", "5", "--keys", str(script), "--out", str(out),
        "--keep-failed",
    )  # fmt: skip
    assert result.returncode == 1, result.stdout + result.stderr  # no handoff: it failed
    assert "seed 5: failed (the handoff did not succeed), recorded; 6 presses" in result.stdout
    (entry,) = read_index(out)
    assert entry.seed == 5 and not entry.success
    episode = read_episode(out / entry.file)
    ticks = 3 * settings.ticks_per_press + settings.gripper_ticks + settings.wait_ticks
    assert episode.num_steps == ticks + settings.settle_ticks
    assert episode.meta.extra == {"task": "handoff", "source": "teleop", "presses": "6"}
    assert episode.camera is not None and episode.camera.num_frames > 0
    assert episode.clouds is not None and episode.clouds.num_frames > 0
    # the commands the presses made: the right arm 3 cm down, then its gripper closed
    first, last = gripper_poses(episode.commands[0]), gripper_poses(episode.commands[-1])
    drop = first["right"].position[2] - last["right"].position[2]
    # the first command is a press's first tick, a quarter of its step down
    first_tick = settings.step_m / settings.ticks_per_press
    assert drop == pytest.approx(3 * settings.step_m - first_tick, abs=2e-3)
    assert episode.commands[-1][GRIPPER["right"]] == 0.0
    left = ARM_JOINTS["left"]
    assert np.allclose(episode.commands[:, left], episode.commands[0, left])
    # at the camera's rate perception saw the cube where it lies, all along
    cube = episode.objects["cube"]
    seen = cube[np.all(np.isfinite(cube), axis=1)]
    assert len(seen) == episode.camera.num_frames
    assert np.allclose(seen, seen[0], atol=0.01) and seen[0][2] < 0.05
    bad = tmp_path / "bad.keys"
    bad.write_text("2 f*3\nq\n")
    result = svip_main("teleop", "--task", "handoff", "--keys", str(bad), "--out", str(out))
    assert result.returncode == 2 and "line 2: 'q' is not a key" in result.stdout


def test_svip_teleop_reads_keys_from_a_terminal(tmp_path) -> None:
    """The terminal UI through a pseudo-terminal: each press reported, Enter ends the
    episode, and the bag (kept though the handoff did not happen) holds the presses."""
    master, slave = os.openpty()
    out = tmp_path / "terminal"
    proc = subprocess.Popen(
        [sys.executable, "-m", "svip.cli", "teleop", "--task", "handoff", "--seed", "6",
         "--out", str(out), "--keep-failed"],
        stdin=slave, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT,
    )  # fmt: skip
    os.close(slave)
    lines = []
    try:
        for line in proc.stdout:  # up to the first status line: the keys are read from then
            lines.append(line)
            if " target " in line:
                break
        os.write(master, b"2rrxv\r")
        rest, _ = proc.communicate(timeout=300)
        stdout = "".join(lines) + rest
    finally:
        os.close(master)
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, stdout
    assert "'x' is no key" in stdout
    assert stdout.count("right target") >= 5  # the start line and one per press
    assert "seed 6: failed (the handoff did not succeed), recorded; 4 presses" in stdout
    episode = read_episode(out / "episode_0006")
    assert episode.meta.extra["presses"] == "4"


def test_segment_finds_the_handoff_in_a_typed_teleoperated_handoff(tmp_path) -> None:
    out = tmp_path / "typed"
    result = svip("teleop", "--task", "handoff", "--typed", "1", "--seed", "3", "--out", str(out))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "typed teleoperation: 1/1 succeeded" in result.stdout
    script = (out / "keys" / "episode_0003.keys").read_text()
    assert script.startswith("# typed handoff, setup id, seed 3")
    skills = tmp_path / "skills"
    result = svip("segment", str(out), "--out", str(skills), "--json", str(tmp_path / "s.json"))
    assert result.returncode == 0, result.stdout + result.stderr
    skeletons = json.loads((tmp_path / "s.json").read_text())["skeletons"]
    (skeleton,) = skeletons.values()
    assert skeleton == ["transit", "transit", "pick", "transfer", "handoff"]
    assert "pick(right,cube) transfer(right,cube) handoff(left,right)" in result.stdout
    effect = json.loads((skills / "effect.json").read_text())["effects"][0]
    assert effect["skill"] == "handoff" and effect["grasp"] == {
        "added": ["left"],
        "removed": ["right"],
    }
    shipped = (ROOT / "config" / "skills" / "handoff" / "domain.pddl").read_text()
    assert (skills / "domain.pddl").read_text() == shipped
