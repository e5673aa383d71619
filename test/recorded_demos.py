"""Fresh demonstration bags for tests: `svip demos` run once per test session and folder."""

from __future__ import annotations

import contextlib
import fcntl
import os
import subprocess
import sys
from collections.abc import Iterator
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


def svip_ok(*command: str, timeout: float = 600, **kwargs) -> subprocess.CompletedProcess:
    """Run `svip COMMAND...` (run_svip); what it gave, or a failed assertion with what it
    printed when it did not exit 0."""
    done = run_svip(*command, timeout=timeout, **kwargs)
    assert done.returncode == 0, f"svip {command[0]} failed:\n{done.stdout}\n{done.stderr}"
    return done


def svip(*command: str) -> str:
    """Run `svip COMMAND...` (svip_ok, 5 min at most); its stdout."""
    return svip_ok(*command, timeout=300).stdout


def run_base(base: Path) -> Path:
    """The folder the recordings of this test run live in: `base` (the session's base temp),
    or under pytest-xdist (scripts/test.sh runs the suite on workers) the run's base temp
    above every worker's own (popen-gwN), so each recording is made once for the whole run."""
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    return base.parent if worker and base.name == f"popen-{worker}" else base


@contextlib.contextmanager
def made_once(out: Path, printed: dict[Path, str]) -> Iterator[bool]:
    """Yields whether `out` is still to be made, holding its lock (the workers of a run wait
    for the one making it); what the command printed is kept beside it (out.printed) and read
    into `printed` where another worker made it."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(f"{out}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        said = Path(f"{out}.printed")
        if said.is_file():
            printed.setdefault(out, said.read_text())
            yield False
            return
        yield True
        if out in printed:
            said.write_text(printed[out])


def record_demos(base: Path, n: int, noise: bool = False) -> Path:
    """`svip demos --n N [--noise]` into base/demos-N[-noise] (kept for the session, the run's
    under xdist: run_base); the folder with the bags and index.json."""
    out = run_base(base) / f"demos-{n}{'-noise' if noise else ''}"
    with made_once(out, RECORDING_OUTPUT) as to_make:
        if to_make:
            command = ["demos", "--n", str(n), "--out", str(out)] + (["--noise"] if noise else [])
            RECORDING_OUTPUT[out] = svip(*command)
    return out


def segmented_skills(base: Path, n: int) -> Path:
    """`svip segment` of record_demos(base, n) into base/skills-N (kept for the session, the
    run's under xdist): the folder with domain.pddl, stream.pddl and the skill dataset."""
    demos = record_demos(base, n)
    skills = run_base(base) / f"skills-{n}"
    printed: dict[Path, str] = {}
    with made_once(skills, printed) as to_make:
        if to_make:
            printed[skills] = svip("segment", str(demos), "--out", str(skills), "--quiet")
    return skills


def record_handoff_demos(base: Path, n: int) -> Path:
    """`svip demos --task handoff --episodes N` into base/handoff-demos-N (kept for the
    session, the run's under xdist); the folder with the bags and index.json."""
    out = run_base(base) / f"handoff-demos-{n}"
    with made_once(out, RECORDING_OUTPUT) as to_make:
        if to_make:
            command = ["demos", "--task", "handoff", "--episodes", str(n), "--out", str(out)]
            RECORDING_OUTPUT[out] = svip(*command)
    return out


def segmented_handoff(base: Path, n: int) -> Path:
    """`svip segment` of record_handoff_demos(base, n) into base/handoff-skills-N (kept for
    the session, the run's under xdist)."""
    demos = record_handoff_demos(base, n)
    skills = run_base(base) / f"handoff-skills-{n}"
    with made_once(skills, SEGMENT_OUTPUT) as to_make:
        if to_make:
            SEGMENT_OUTPUT[skills] = svip("segment", str(demos), "--out", str(skills), "--quiet")
    return skills
