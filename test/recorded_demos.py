"""Fresh demonstration bags for tests: `svip demos` run once per test session and folder."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# What `svip demos` printed when record_demos recorded a folder (this session: the folders live
# in the session's base temp), for the tests of the command itself (test_demos).
RECORDING_OUTPUT: dict[Path, str] = {}
# What `svip segment --quiet` printed when segmented_handoff segmented a folder (for the tests of
# the handoff's segmentation, test_handoff_demo).
SEGMENT_OUTPUT: dict[Path, str] = {}


def run_svip(*command: str, timeout: float = 300, **kwargs) -> subprocess.CompletedProcess:
    """Run `svip COMMAND...` from the project root (5 min at most), its output captured."""
    return subprocess.run(
        [sys.executable, "-m", "svip.cli", *command],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        **kwargs,
    )


def svip(*command: str) -> str:
    """Run `svip COMMAND...` (run_svip); its stdout, or a failed assertion with what it
    printed."""
    done = run_svip(*command)
    assert done.returncode == 0, f"svip {command[0]} failed:\n{done.stdout}\n{done.stderr}"
    return done.stdout


def record_demos(base: Path, n: int, noise: bool = False) -> Path:
    """`svip demos --n N [--noise]` into base/demos-N[-noise] (kept for the session); the
    folder with the bags and index.json. svip demos is resumable, so this is cheap the second
    time."""
    out = base / f"demos-{n}{'-noise' if noise else ''}"
    if not (out / "index.json").is_file():
        command = ["demos", "--n", str(n), "--out", str(out)] + (["--noise"] if noise else [])
        RECORDING_OUTPUT[out] = svip(*command)
    return out


def segmented_skills(base: Path, n: int) -> Path:
    """`svip segment` of record_demos(base, n) into base/skills-N (kept for the session): the
    folder with domain.pddl, stream.pddl and the skill dataset."""
    demos = record_demos(base, n)
    skills = base / f"skills-{n}"
    if not (skills / "domain.pddl").is_file():
        svip("segment", str(demos), "--out", str(skills), "--quiet")
    return skills


def record_handoff_demos(base: Path, n: int) -> Path:
    """`svip demos --task handoff --episodes N` into base/handoff-demos-N (kept for the
    session); the folder with the bags and index.json."""
    out = base / f"handoff-demos-{n}"
    if not (out / "index.json").is_file():
        command = ["demos", "--task", "handoff", "--episodes", str(n), "--out", str(out)]
        RECORDING_OUTPUT[out] = svip(*command)
    return out


def segmented_handoff(base: Path, n: int) -> Path:
    """`svip segment` of record_handoff_demos(base, n) into base/handoff-skills-N (kept for
    the session)."""
    demos = record_handoff_demos(base, n)
    skills = base / f"handoff-skills-{n}"
    if not (skills / "domain.pddl").is_file():
        SEGMENT_OUTPUT[skills] = svip("segment", str(demos), "--out", str(skills), "--quiet")
    return skills
