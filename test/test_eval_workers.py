"""`svip eval --workers N` (svip.evaluation.workers): trials on Ray workers give the serial run's
records for the same seeds, an interrupted run resumes from its trial log, and the private Ray
of a run leaves no process behind, Ctrl-C included. Run as a user would, through the command."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from conftest import wait_for
from test_tables import CountingAgent

from svip.cli import main
from svip.evaluation.harness import run_one, run_trials

# Four trials of the insertion from `id` with ideal perception, each cut at 2 s of simulated
# time: the records (plans, control steps, the referee's verdict) are what is compared, not the
# insertion's success; whole trials made this test take 4 minutes on the loaded 2 cores.
# 8 trials: the run with workers interrupted once one is on file has several left to resume,
# however loaded the machine
RUN = ["eval", "--setup", "id", "--perception", "ideal", "--episode-limit", "2", "--seed", "0",
       "--trials", "8"]  # fmt: skip
# the serial run's records against the workers': 4 trials, two on each of the 2 workers
COMPARED = [*RUN[:-1], "4"]
# what differs between runs of the same trials: how long they took
TIMED = ("wall_time", "planning_time")


def svip_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONHASHSEED"}
    return {**env, **extra}


def svip(*args: str, env: dict[str, str], timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "svip.cli", *args], capture_output=True, text=True,
        timeout=timeout, env=env, stdin=subprocess.DEVNULL,
    )  # fmt: skip


def untimed(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMED} for r in records]


def ray_processes(marker: str) -> list[str]:
    """Processes started with this RAY_TMPDIR (Ray's processes rename themselves, their
    environment stays)."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and marker.encode() in (proc / "environ").read_bytes():
                found.append(f"{proc.name} {(proc / 'cmdline').read_bytes()[:80]!r}")
        except OSError:  # gone, or not ours to read
            continue
    return found


def wait_for_no_ray(folder: str) -> None:
    marker = f"RAY_TMPDIR={folder}"
    wait_for(lambda: not ray_processes(marker), 60, "the run's Ray processes to end", 0.5)


@pytest.fixture
def ray_tmp():
    """A RAY_TMPDIR of the test's own, that marks its Ray processes; none is left after it."""
    # Ray's sockets live under it: a short path (a socket's path has ~107 bytes)
    with tempfile.TemporaryDirectory(prefix="svipray", dir="/tmp") as folder:
        yield folder
        wait_for_no_ray(folder)


def test_bad_worker_options_are_errors_before_any_trial(capsys) -> None:
    assert main([*RUN, "--workers", "0"]) == 2
    assert "--workers must be >= 1, got 0" in capsys.readouterr().out
    assert main([*RUN, "--workers", "2", "--address", "127.0.0.1:9"]) == 2  # nothing listens
    assert "--address 127.0.0.1:9: no Ray cluster answers there" in capsys.readouterr().out
    assert main(["eval", "--skill", "insert", "--workers", "2"]) == 2
    assert "not --skill" in capsys.readouterr().err
    assert main(["tables", "--quick", "--workers", "0"]) == 2
    assert "--workers must be >= 1" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.timeout(900)  # two runs of the command, each of 4 trials
def test_workers_give_the_serial_records(tmp_path, ray_tmp) -> None:
    """The serial run on PYTHONHASHSEED=0; the run with workers from a driver on a random hash
    seed (the workers get 0, evaluation.yaml's hash_seed) gives the same records, and leaves no
    Ray process behind."""
    serial = svip(
        *COMPARED, "--json", str(tmp_path / "serial.json"), env=svip_env(PYTHONHASHSEED="0")
    )
    assert serial.returncode == 0, serial.stdout + serial.stderr
    expected = json.loads((tmp_path / "serial.json").read_text())["records"]
    assert [r["seed"] for r in expected] == list(range(4))

    out = tmp_path / "workers.json"
    command = [sys.executable, "-m", "svip.cli", *COMPARED, "--workers", "2", "--json", str(out)]
    env = svip_env(RAY_TMPDIR=ray_tmp)
    run = svip(*command[3:], env=env)
    assert run.returncode == 0, run.stdout + run.stderr
    wait_for_no_ray(ray_tmp)
    got = json.loads(out.read_text())["records"]
    assert untimed(got) == untimed(expected)
    assert not list(tmp_path.glob("workers.trials-*.jsonl"))  # the run is whole in its JSON


@pytest.mark.slow
@pytest.mark.timeout(900)  # two runs of the command, of 8 trials in all
def test_an_interrupted_run_with_workers_resumes(tmp_path, ray_tmp) -> None:
    """A run with workers started as a shell without job control starts a background job
    (SIGINT ignored: the test suite itself may run so) and stopped as Ctrl-C stops it, by
    SIGINT to its process group, once a trial is on file: it ends at once, without its JSON,
    and leaves no Ray process; the same command again runs only the trials it lacks."""
    out = tmp_path / "workers.json"
    command = [sys.executable, "-m", "svip.cli", *RUN, "--workers", "2", "--json", str(out)]
    env = svip_env(RAY_TMPDIR=ray_tmp)
    log_path = tmp_path / "first.log"
    ignored = signal.signal(signal.SIGINT, signal.SIG_IGN)  # the child inherits it ignored
    try:
        with log_path.open("w") as log:
            first = subprocess.Popen(
                command, stdout=log, stderr=subprocess.STDOUT, env=env,
                stdin=subprocess.DEVNULL, start_new_session=True,
            )  # fmt: skip
    finally:
        signal.signal(signal.SIGINT, ignored)
    try:
        trial_log = wait_for(
            lambda: next((p for p in tmp_path.glob("workers.trials-*.jsonl") if p.stat().st_size),
                         None),
            300, "a trial on file", interval=0.2,
        )  # fmt: skip
        os.killpg(first.pid, signal.SIGINT)
        code = first.wait(timeout=120)
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
    output = log_path.read_text()
    assert code == 130, output
    assert f"svip eval: interrupted (the trials ended are in {trial_log}" in output, output
    assert not out.exists(), output
    wait_for_no_ray(ray_tmp)
    on_file = trial_log.read_text().count("\n")  # complete lines: the records kept
    assert 1 <= on_file < 8, output
    again = svip(*command[3:], env=env)
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"{on_file} trials on file, {8 - on_file} to run" in again.stdout, again.stdout
    assert [r["seed"] for r in json.loads(out.read_text())["records"]] == list(range(8))
    assert not trial_log.exists()


class ReversedPool:
    """A pool whose trials end last seed first (as workers may end them), each run by the
    harness's run_one on one agent."""

    def __init__(self, agent) -> None:
        self.agent, self.name = agent, agent.name

    def trials(self, setup, seeds, planning_limit_s):
        for seed in reversed(seeds):
            yield run_one(self.agent, setup, seed, planning_limit_s)


def test_records_that_end_in_any_order_are_kept_and_summarised_in_seed_order() -> None:
    ended = []
    summary = run_trials(
        ReversedPool(CountingAgent()), "id", [5, 6, 7], progress=False, on_record=ended.append
    )
    assert [r.seed for r in ended] == [7, 6, 5]  # logged as they end
    assert [r["seed"] for r in summary["records"]] == [5, 6, 7]
    assert summary["trials"] == 3 and summary["success_rate"] == pytest.approx(1 / 3)
