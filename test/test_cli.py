"""The `svip` command line, run as a user would (the program itself: its help, an unknown
command, a picture written); the commands' argument checks through its main in this process
(conftest.svip_main: the same exit codes and messages, without seconds of imports each)."""

from __future__ import annotations

import subprocess
import sys

from conftest import svip_main
from PIL import Image


def svip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "svip.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_help_lists_the_commands() -> None:
    result = svip("--help")
    assert result.returncode == 0
    for command in ("launch", "render"):
        assert command in result.stdout


def test_unknown_command_is_an_error() -> None:
    result = svip("fly")
    assert result.returncode != 0 and "unknown command 'fly'" in result.stderr


def test_render_writes_a_picture_of_the_setup(tmp_path) -> None:
    out = tmp_path / "scene.png"
    result = svip(
        "render",
        "--setup",
        "xyh-ood",
        "--seed",
        "3",
        "--out",
        str(out),
        "--width",
        "160",
        "--height",
        "120",
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "xyh-ood" in result.stdout
    image = Image.open(out)
    assert image.size == (160, 120)
    colours = image.getcolors(maxcolors=1 << 20)
    assert colours is None or len(colours) > 10  # not blank


def test_render_reports_bad_input(tmp_path) -> None:
    result = svip_main("render", "--camera", "nope", "--out", str(tmp_path / "x.png"))
    assert result.returncode == 2 and "unknown camera 'nope'" in result.stdout
    result = svip_main("render", "--setup", "moon")
    assert result.returncode == 2 and "unknown setup 'moon' of task 'insertion'" in result.stdout
    result = svip_main("render", "--task", "clearance", "--setup", "table-to-bin:9")
    assert result.returncode == 2 and "places 3 to 8 objects, not 9" in result.stdout


def test_eval_rejects_bad_arguments_before_any_trial() -> None:
    bad_setup = svip_main("eval", "--setup", "nope", "--trials", "1")
    assert bad_setup.returncode == 2 and "unknown setup 'nope'" in bad_setup.stderr
    no_trials = svip_main("eval", "--setup", "id", "--trials", "0")
    assert no_trials.returncode == 2 and "--trials" in no_trials.stdout + no_trials.stderr
    bad_region = svip_main("eval", "--setup", "id", "--trials", "1", "--region", "pad:0.1,0.2")
    assert bad_region.returncode == 2
    assert "NAME:X,Y,HALF_X,HALF_Y" in bad_region.stdout + bad_region.stderr


def test_eval_takes_a_task_and_checks_its_setups_and_agents() -> None:
    """--task names the cell: a setup of another task is named with the task's own."""
    wrong_task = svip_main("eval", "--task", "handoff", "--setup", "xy-ood", "--trials", "1")
    assert wrong_task.returncode == 2
    assert "unknown setup 'xy-ood' of task 'handoff'; valid setups: id, ood" in wrong_task.stderr
    unknown = svip_main("eval", "--task", "stack", "--setup", "id", "--trials", "1")
    assert unknown.returncode == 2 and "invalid choice: 'stack'" in unknown.stderr
    baseline = svip_main(
        "eval", "--task", "handoff", "--setup", "id", "--agent", "dp", "--trials", "1"
    )
    assert baseline.returncode == 2
    assert "the baselines are trained on insertion only" in baseline.stdout
    with_skill = svip_main("eval", "--task", "handoff", "--skill", "handoff", "--trials", "1")
    assert with_skill.returncode == 2 and "leave --task out" in with_skill.stderr
    assert "--task {insertion,handoff,combined,clearance}" in svip_main("eval", "--help").stdout
