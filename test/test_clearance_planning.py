"""svip bench clearance-planning's summary (core, no planning here: the benchmark itself is a
long run) and its command line's checks."""

from __future__ import annotations

import subprocess
import sys

import pytest

from svip.benchmarks.clearance_planning import summary_rows, table


def scene(count: int, seed: int, times: list[float], whole: float, solved: bool = True) -> dict:
    return {
        "objects": count,
        "seed": seed,
        "placements": [{"goal": "", "solved": True, "planning_s": t, "actions": 4} for t in times],
        "whole": {"solved": solved, "planning_s": whole},
    }


def test_rows_give_each_count_its_placements_and_the_whole_goal() -> None:
    rows = summary_rows(
        [
            scene(3, 0, [1.0, 2.0, 3.0], 30.0, solved=False),
            scene(3, 1, [1.0, 1.0, 5.0], 10.0),
            scene(4, 0, [2.0, 2.0, 2.0, 2.0], 30.0, solved=False),
        ]
    )
    three, four = rows
    assert three["objects"] == 3 and three["scenes"] == 2
    assert three["placement_median_s"] == pytest.approx(1.5)
    assert three["placement_max_s"] == 5.0
    assert three["agenda_total_median_s"] == pytest.approx(6.5)
    assert three["whole_solved"] == 0.5 and three["whole_median_s"] == 20.0
    assert four["agenda_total_median_s"] == 8.0 and four["whole_solved"] == 0.0
    text = table(rows, 30.0)
    assert "| 3 | 2 | 1.50 / 5.00 | 100 % | 6.5 | 50 % | 20.0 |" in text
    assert "within 30 s" in text


def test_the_command_wants_a_seed() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "svip.cli", "bench", "clearance-planning"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 2 and "--seed (>= 0) is required" in out.stdout
