"""`svip tables` (svip.evaluation.tables): Wilson intervals, the resumable trial logs, a run
interrupted and resumed, and a real smoke run of the command."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import pytest

from svip.evaluation.harness import TrialRecord
from svip.evaluation.tables import TablesSettings, TrialLog, run_tables, wilson_interval
from svip.files import FileError


def test_wilson_interval_matches_known_values() -> None:
    assert wilson_interval(50, 50) == pytest.approx((0.9287, 1.0), abs=1e-4)
    assert wilson_interval(0, 20) == pytest.approx((0.0, 0.1611), abs=1e-4)
    low, high = wilson_interval(27, 50)  # DP's 54 % over 50 trials
    assert low == pytest.approx(0.4040, abs=1e-4) and high == pytest.approx(0.6703, abs=1e-4)


def test_a_torn_last_line_is_dropped_and_the_log_goes_on(tmp_path) -> None:
    log = TrialLog(tmp_path / "svip" / "id.jsonl")
    log.append(TrialRecord("id", 5, True, 7, 0.3))
    with log.path.open("a") as f:
        f.write('{"setup": "id", "seed": 6, "succ')  # a crash in the middle of a write
    assert list(log.records()) == [5]
    log.append(TrialRecord("id", 6, False, 0, 0.1))
    assert {s: r["success"] for s, r in log.records().items()} == {5: True, 6: False}


def test_a_bad_line_names_the_file(tmp_path) -> None:
    path = tmp_path / "id.jsonl"
    path.write_text('{"seed": 1}\nnot json\n')
    with pytest.raises(FileError, match=r"id\.jsonl: line 2 is not a trial record .*; delete the"):
        TrialLog(path).records()


class CountingAgent:
    """An agent whose trial outcome is its seed's parity; it stops the run (as Ctrl-C would)
    after `stop_after` trials."""

    name = "SViP"

    def __init__(self, stop_after: int | None = None) -> None:
        self.ran: list[int] = []
        self.stop_after = stop_after

    def run_trial(self, setup: str, seed: int) -> TrialRecord:
        if self.stop_after is not None and len(self.ran) == self.stop_after:
            raise KeyboardInterrupt
        self.ran.append(seed)
        return TrialRecord(setup, seed, seed % 2 == 0, 7, 0.5, control_steps=100, sim_time=2.0)


def test_an_interrupted_run_resumes_with_the_trials_it_lacks(tmp_path) -> None:
    settings = dataclasses.replace(TablesSettings.load(), seed=40)
    settings = dataclasses.replace(
        settings, quick=dataclasses.replace(settings.quick, setups=("id", "xy-ood"), trials=4)
    )
    first = CountingAgent(stop_after=5)
    with pytest.raises(KeyboardInterrupt):
        run_tables(settings, lambda _n: first, tmp_path, quick=True, progress=False)
    assert first.ran == [40, 41, 42, 43, 40]
    second = CountingAgent()
    summaries = run_tables(settings, lambda _n: second, tmp_path, quick=True, progress=False)
    assert second.ran == [41, 42, 43]  # xy-ood's seeds not on file; id's were all kept
    for setup in ("id", "xy-ood"):
        s = summaries["quick"][setup]["svip"]
        assert s["trials"] == 4 and s["success_rate"] == 0.5
        assert [r["seed"] for r in s["records"]] == [40, 41, 42, 43]


# The smoke run's one real SViP trial (planning, then execution in the cell) is cut at 2 s of
# simulated time: this test is about the command (a trial run through it, the tables written,
# the run resumed), not about the trial's success, which `svip tables` itself measures; a whole
# trial made it the suite's slowest test (89 s).
QUICK = ["tables", "--quick", "--seed", "700", "--episode-limit", "2"]


@pytest.mark.slow
def test_svip_tables_quick_writes_the_tables(tmp_path) -> None:
    out = tmp_path / "tables"
    done = subprocess.run(
        [sys.executable, "-m", "svip.cli", *QUICK, "--out", str(out)],
        capture_output=True, text=True, timeout=900, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    text = (out / "tables.md").read_text()
    assert "| id | SViP | 1 |" in text and "[" in text  # a row with its interval
    document = json.loads((out / "tables.json").read_text())
    record = document["tables"]["quick"]["id"]["svip"]["records"][0]
    assert record["seed"] == 700 and record["control_steps"] > 0
    # a real trial: SViP planned its sequence, then ran under the command's --episode-limit,
    # stopped at the step past 2 s at 50 Hz
    assert record["plan"] and record["planning_time"] > 0
    assert "episode limit of 2 s" in record["message"] and record["control_steps"] == 101
    assert (out / "tables.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = subprocess.run(  # resumed: nothing left to run
        [sys.executable, "-m", "svip.cli", *QUICK, "--out", str(out)],
        capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert again.returncode == 0 and "to run" not in again.stdout, again.stdout
