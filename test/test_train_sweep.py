"""`svip train --sweep` (svip.learning.sweep): the runs of a sweep as Ray tasks, each into its
folder with its manifest, and sweep.json over them; --set's changes reach the training; bad
sweeps are errors before any run. Run as a user would, through the command."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys

import pytest
from recorded_demos import ROOT, record_demos, segmented_skills
from test_eval_workers import ray_tmp, svip_env, wait_for_no_ray  # noqa: F401 (a fixture)

from svip.cli import main

# the q generator alone, 20 steps: the sweep's machinery, not the models, is under test
QUICK = ["train", "--quick", "--parts", "q", "--max-steps", "20"]


@pytest.mark.parametrize(
    ("options", "error"),
    [
        (["--sweep", "seed=0,1"], "--sweep needs --out"),
        (["--sweep", "colour=red", "--out", "x"], "--sweep colour: choose from seed, head"),
        (["--sweep", "seed=0,a", "--out", "x"], "--sweep seed=a: must be an integer >= 0"),
        (["--sweep", "seed=0,0", "--out", "x"], "--sweep seed: a value is given twice"),
        (["--sweep", "head=mlp", "--out", "x"], "--sweep head=mlp: choose from diffusion"),
        (["--sweep", "seed=../1", "--out", "x"], "(it names the run's folder)"),
        (["--sweep", "seed=0", "--sweep", "seed=1", "--out", "x"], "--sweep seed is given twice"),
        (["--sweep", "policy.rate=1", "--out", "x"], "no training-run key 'rate' in policy"),
        (["--sweep", "planner.lr=1", "--out", "x"], "no section 'planner'"),
        (["--sweep", "policy.steps=1.5", "--out", "x"], "policy.steps=1.5: must be an integer"),
        (["--sweep", "seed=0", "--set", "policy.lr=-1", "--out", "x"], "must be finite and >= 0"),
        (["--sweep", "seed=0", "--set", "policy.seed=3", "--out", "x"], "--seed sets the seed"),
        (["--sweep", "seed=0", "--workers", "0", "--out", "x"], "--workers must be >= 1"),
        (["--sweep", "seed=0", "--baseline", "dp"], "not --baseline's"),
    ],
)
def test_a_bad_sweep_is_an_error_before_any_run(tmp_path, capsys, options, error) -> None:
    out = tmp_path / "x"
    assert main([*QUICK, *(str(out) if o == "x" else o for o in options)]) == 2
    assert error in capsys.readouterr().err
    assert not out.exists()


def test_a_bad_set_is_an_error_before_any_training(tmp_path, capsys) -> None:
    out = tmp_path / "models"
    assert main([*QUICK, "--set", "q_generator.lr=fast", "--out", str(out)]) == 2
    assert "--set q_generator.lr=fast: must be a number" in capsys.readouterr().err
    assert main([*QUICK, "--set", "lr=1e-3", "--out", str(out)]) == 2
    assert "--set 'lr=1e-3': expected SECTION.KEY=VALUE" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.timeout(900)  # demonstrations recorded and segmented (once per session), 5 trainings
def test_a_sweep_trains_each_run_into_its_folder(tmp_path_factory, tmp_path, ray_tmp) -> None:  # noqa: F811
    demos = record_demos(tmp_path_factory.getbasetemp(), 2)
    skills = segmented_skills(tmp_path_factory.getbasetemp(), 2)
    out = tmp_path / "sweep"
    data = ["--demos", str(demos), "--skills", str(skills)]
    command = [*QUICK, *data, "--out", str(out), "--workers", "2",
               "--sweep", "seed=0,1", "--sweep", "q_generator.lr=1e-3,1e-5"]  # fmt: skip
    done = subprocess.run(
        [sys.executable, "-m", "svip.cli", *command], cwd=ROOT, capture_output=True, text=True,
        timeout=600, env=svip_env(RAY_TMPDIR=ray_tmp), stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert "4 of 4 runs trained" in done.stdout, done.stdout
    wait_for_no_ray(ray_tmp)

    sweep = json.loads((out / "sweep.json").read_text())
    assert sweep["command"] == shlex.join(["svip", *command])
    folders = ["seed-0_q_generator.lr-1e-3", "seed-0_q_generator.lr-1e-5",
               "seed-1_q_generator.lr-1e-3", "seed-1_q_generator.lr-1e-5"]  # fmt: skip
    assert [e["folder"] for e in sweep["runs"]] == folders
    loss = {}
    for entry in sweep["runs"]:
        assert entry["exit"] == 0, entry
        folder = out / entry["folder"]
        manifest = json.loads((folder / "manifest.json").read_text())
        assert manifest["seed"] == int(entry["values"]["seed"])
        assert manifest["command"] == entry["command"]
        assert f"--set q_generator.lr={entry['values']['q_generator.lr']}" in entry["command"]
        assert (folder / "q_generator.pt").is_file() and (folder / "train.log").is_file()
        loss[entry["folder"]] = manifest["metrics"]["q_generator"]["final_loss"]
        assert entry["final_loss"] == {"q_generator": loss[entry["folder"]]}
    # the learning rate reached the training: 100x smaller, another loss from the same seed
    assert loss[folders[0]] != loss[folders[1]] and loss[folders[2]] != loss[folders[3]]
    assert loss[folders[0]] != loss[folders[2]]  # and the seed did

    # a run's command trains its folder alone again, to the same loss
    again = sweep["runs"][3]
    words = shlex.split(again["command"])
    assert words[:2] == ["svip", "train"]
    alone = subprocess.run(
        [sys.executable, "-m", "svip.cli", *words[1:]], cwd=ROOT, capture_output=True,
        text=True, timeout=600, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert alone.returncode == 0, alone.stdout + alone.stderr
    manifest = json.loads((out / again["folder"] / "manifest.json").read_text())
    assert manifest["metrics"]["q_generator"]["final_loss"] == loss[again["folder"]]
