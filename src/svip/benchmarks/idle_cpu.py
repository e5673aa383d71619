"""Idle-graph CPU benchmark, the part without ROS: the CPU time a process (and the processes it
started) has used, read from /proc, and the report of `svip bench idle-cpu` (the graph side is
svip_planner.idle_cpu_bench).

A node's share is (utime + stime) of its process tree over a window of wall time, in per cent
of one core: 100 % is one core kept busy. The children count because a node may run in a child
of the process the launcher started (an interpreter that re-executes itself, a helper).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from svip.files import write_json_atomic

PROC = Path("/proc")


def _stat_fields(pid: int) -> list[str] | None:
    """The fields of /proc/<pid>/stat after the command name (None if the process is gone)."""
    try:
        text = (PROC / str(pid) / "stat").read_text()
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return None
    # the command name is in parentheses and may hold spaces or parentheses itself
    return text[text.rindex(")") + 2 :].split()


def _children(pid: int) -> list[int]:
    out = []
    for task in (PROC / str(pid) / "task").glob("*"):
        try:
            out.extend(int(c) for c in (task / "children").read_text().split())
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            continue
    return out


def tree_cpu_seconds(pid: int) -> float | None:
    """utime + stime of process `pid` and its live descendants, in seconds (None if `pid` is
    gone). Fields 14 and 15 of /proc/<pid>/stat count every thread of the process."""
    ticks = os.sysconf("SC_CLK_TCK")
    fields = _stat_fields(pid)
    if fields is None:
        return None
    total = (int(fields[11]) + int(fields[12])) / ticks  # utime, stime (fields 14, 15)
    for child in _children(pid):
        total += tree_cpu_seconds(child) or 0.0
    return total


@dataclass(frozen=True)
class IdleSample:
    """Per cent of one core per node over `seconds` of wall time."""

    mode: str
    seconds: float
    percent: dict[str, float]

    @property
    def total(self) -> float:
        return sum(self.percent.values())


def sample_idle(
    pids: Mapping[str, int], seconds: float, pid_now: Callable[[str], int | None]
) -> dict[str, float]:
    """Each node's CPU over `seconds`, in per cent of a core. `pid_now(name)` is checked at the
    end: a node restarted meanwhile (another pid) or gone is a RuntimeError, not a figure."""
    if seconds <= 0:
        raise ValueError(f"sampling window must be > 0 s, got {seconds}")
    before = {name: tree_cpu_seconds(pid) for name, pid in pids.items()}
    t0 = time.monotonic()
    time.sleep(seconds)
    wall = time.monotonic() - t0
    after = {name: tree_cpu_seconds(pid) for name, pid in pids.items()}
    out = {}
    for name, pid in pids.items():
        if before[name] is None or after[name] is None or pid_now(name) != pid:
            raise RuntimeError(f"node {name} (pid {pid}) exited or restarted while sampled")
        out[name] = 100.0 * (after[name] - before[name]) / wall
    return out


def report(samples: list[IdleSample], json_path: str | None = None) -> None:
    names = sorted({n for s in samples for n in s.percent})
    width = max(len(n) for n in names) if names else 4
    header = "".join(f"{s.mode:>12s}" for s in samples)
    print(f"{'node':{width}s}{header}   (% of one core, idle)")
    for name in names:
        row = "".join(f"{s.percent.get(name, float('nan')):11.1f}%" for s in samples)
        print(f"{name:{width}s}{row}")
    print(f"{'total':{width}s}" + "".join(f"{s.total:11.1f}%" for s in samples))
    if json_path:
        data = {
            s.mode: {"seconds": s.seconds, "percent": s.percent, "total": s.total} for s in samples
        }
        write_json_atomic(Path(json_path), data)
        print(f"wrote {json_path}")


__all__ = ["IdleSample", "report", "sample_idle", "tree_cpu_seconds"]
