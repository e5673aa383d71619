"""What a running node graph holds, and what it leaves behind once it is shut down.

Per node process (the supervisor's pids): its resident memory (VmRSS), thread count and open
file descriptors, and those of its descendants, read from /proc (Linux only; no ROS here).
After the graph is stopped, `GraphResources.after_shutdown` lists what was left: any process a
node was or started still alive (a pid seen while sampling, or one in a node's session: each
node is started in a session of its own, so a child that a dead node left to init is found
too) and the Fast DDS shared-memory files (svip.launch.shm) that the nodes had open and that
are still in /dev/shm with no process holding them.

Samples are taken when asked (`sample`); a long run takes one at its start, every N trials
and at its end, so that growth shows as a series rather than two points.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

from svip.launch import shm

PROC = Path("/proc")


@dataclass(frozen=True)
class ProcessUsage:
    pid: int
    rss_mb: float  # resident memory of the process itself
    threads: int
    fds: int  # open file descriptors
    children: tuple[int, ...] = ()  # descendant pids
    children_rss_mb: float = 0.0  # their resident memory, together


def _status(pid: int) -> dict[str, str] | None:
    try:
        text = (PROC / str(pid) / "status").read_text()
    except OSError:
        return None
    out = {}
    for line in text.splitlines():
        key, _, value = line.partition(":")
        out[key] = value.strip()
    return out


def _stat_fields(pid: int) -> list[str] | None:
    """/proc/PID/stat's fields after the command name (which may hold spaces): state first."""
    try:
        text = (PROC / str(pid) / "stat").read_text()
    except OSError:
        return None
    return text[text.rfind(")") + 2 :].split()


def alive(pid: int) -> bool:
    """Whether `pid` runs (a zombie, dead but not yet reaped, does not)."""
    fields = _stat_fields(pid)
    return fields is not None and fields[0] not in ("Z", "X")


def _find_malloc_trim():
    """glibc's malloc_trim, looked up once; None where the C library has none."""
    libc = ctypes.util.find_library("c")
    trim = getattr(ctypes.CDLL(libc), "malloc_trim", None) if libc else None
    if trim is not None:
        trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    return trim


_MALLOC_TRIM = _find_malloc_trim()


def return_freed_memory() -> bool:
    """Hand the free pages of the C heap back to the system (glibc's malloc_trim(0), every
    arena); False where the C library has no malloc_trim (nothing is done there).

    A long-lived process that allocates and frees much per request on a pool of threads calls
    this after each request. Why: glibc keeps what is freed in the arena of the thread that
    freed it, and after a large block is freed it raises its mmap threshold, so the next large
    blocks come from those arenas too; their freed pages stay resident. The planner node makes
    two collision worlds (MuJoCo models and data, FCL and OMPL objects) for each plan on one of
    its executor's threads: its RSS rose by about 3 MB a request while the Python objects alive
    and the memory Python had allocated stayed the same (docs/decisions.md, "The planner's
    memory")."""
    if _MALLOC_TRIM is None:
        return False
    _MALLOC_TRIM(0)
    return True


def _pids() -> list[int]:
    return [int(p.name) for p in PROC.iterdir() if p.name.isdigit()]


def descendants(pid: int) -> list[int]:
    """Every live process under `pid` (children, their children, ...)."""
    parent: dict[int, int] = {}
    for other in _pids():
        fields = _stat_fields(other)
        if fields is not None and fields[0] not in ("Z", "X"):
            parent[other] = int(fields[1])
    out, frontier = [], {pid}
    while frontier:
        frontier = {p for p, pp in parent.items() if pp in frontier and p not in out}
        out.extend(sorted(frontier))
    return out


def in_sessions(sessions: set[int]) -> list[int]:
    """Live processes whose session id is one of `sessions`."""
    out = []
    for pid in _pids():
        fields = _stat_fields(pid)
        if fields is not None and fields[0] not in ("Z", "X") and int(fields[4]) in sessions:
            out.append(pid)
    return sorted(out)


def _rss_mb(status: dict[str, str]) -> float:
    return int(status.get("VmRSS", "0 kB").split()[0]) / 1024.0


def process_usage(pid: int) -> ProcessUsage | None:
    """The process's usage now; None when it is gone."""
    status = _status(pid)
    if status is None or not alive(pid):
        return None
    try:
        fds = len(os.listdir(PROC / str(pid) / "fd"))
    except OSError:
        fds = -1  # not ours to read
    children = descendants(pid)
    child_rss = sum(_rss_mb(s) for s in map(_status, children) if s is not None)
    return ProcessUsage(
        pid,
        round(_rss_mb(status), 1),
        int(status.get("Threads", "0")),
        fds,
        tuple(children),
        round(child_rss, 1),
    )


def shm_files_of(pid: int, shm_dir: Path = shm.SHM_DIR) -> set[str]:
    """Names of the files in `shm_dir` that `pid` has open or mapped."""
    prefix = f"{shm_dir}/"
    names = set()
    fd_dir = PROC / str(pid) / "fd"
    try:
        links = [os.readlink(fd_dir / fd) for fd in os.listdir(fd_dir)]
    except OSError:
        links = []
    try:
        maps = (PROC / str(pid) / "maps").read_text().splitlines()
    except OSError:
        maps = []
    for path in links + [line.split(maxsplit=5)[-1] for line in maps if prefix in line]:
        if path.startswith(prefix):
            names.add(path[len(prefix) :].removesuffix(" (deleted)"))
    return names


class GraphResources:
    """Samples of a graph's node processes and, after its shutdown, what it left.

    `pids` gives the node name -> pid of the nodes running now (a restarted node's new pid
    shows up in the next sample); `client` names this process's own row (the client node of
    `svip eval --ros`), None for none.
    """

    def __init__(
        self,
        pids: Callable[[], dict[str, int]],
        client: str | None = "client",
        shm_dir: Path = shm.SHM_DIR,
    ) -> None:
        self.pids = pids
        self.client = client
        self.shm_dir = Path(shm_dir)
        self.started = time.monotonic()
        self.samples: list[dict] = []
        self.seen: dict[int, str] = {}  # every pid of a node or of its descendants -> node
        self.sessions: dict[int, str] = {}  # node pid (its own session) -> node
        self.shm_seen: set[str] = set()  # segments and ports the nodes had open (no suffix)

    @classmethod
    def of_supervisor(cls, supervisor, **kwargs) -> GraphResources:
        """For a svip.launch.Supervisor's nodes."""

        def pids() -> dict[str, int]:
            out = {}
            for name, proc in supervisor.nodes.items():
                if proc.process is not None and proc.process.poll() is None:
                    out[name] = proc.process.pid
            return out

        return cls(pids, **kwargs)

    def sample(self, label: str, trials: int | None = None) -> dict:
        """One sample of every node running now (and of this process); kept and returned."""
        rows: dict[str, dict] = {}
        targets = dict(self.pids())
        for name, pid in targets.items():
            self.sessions[pid] = name
        if self.client:
            targets[self.client] = os.getpid()
        for name, pid in targets.items():
            usage = process_usage(pid)
            if usage is None:
                rows[name] = {"pid": pid, "gone": True}
                continue
            if name != self.client:
                for p in (pid, *usage.children):
                    self.seen[p] = name
                    self.shm_seen |= {_owner_name(f) for f in shm_files_of(p, self.shm_dir)}
            row = asdict(usage)
            row["children"] = list(usage.children)
            rows[name] = row
        out = {"label": label, "elapsed_s": round(time.monotonic() - self.started, 1)}
        if trials is not None:
            out["trials"] = trials
        out["processes"] = rows
        self.samples.append(out)
        return out

    def after_shutdown(self) -> dict:
        """What the stopped graph left: processes still alive, shared-memory files unheld."""
        leaked = {p: n for p, n in self.seen.items() if alive(p)}
        for pid in in_sessions(set(self.sessions)):
            leaked.setdefault(pid, self.sessions.get(_session(pid), "?"))
        left = [
            f.name
            for f in shm.stale_files(0.0, self.shm_dir, min_age_s=0.0)
            if _owner_name(f.name) in self.shm_seen
        ]
        return {
            "leaked_processes": [
                {"pid": p, "node": n, "command": _command(p)} for p, n in sorted(leaked.items())
            ],
            "shm_seen": len(self.shm_seen),
            "shm_left": sorted(left),
        }


def _session(pid: int) -> int:
    fields = _stat_fields(pid)
    return int(fields[4]) if fields else -1


def _owner_name(name: str) -> str:
    """The segment or port file a shared-memory file belongs to (its lock or semaphore)."""
    if name.startswith("sem.") and name.endswith("_mutex"):
        return name[4:-6]
    for suffix in ("_el", "_sl"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def _command(pid: int) -> str:
    try:
        return (PROC / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
    except OSError:
        return ""


def summary_lines(samples: list[dict], shutdown: dict | None = None) -> list[str]:
    """Each process's RSS and threads at the first and the last sample, and what shutdown left."""
    if not samples:
        return ["resources: no sample"]
    first, last = samples[0], samples[-1]
    lines = [
        f"resources: {len(samples)} samples, {first['label']} (trials {first.get('trials', '-')})"
        f" -> {last['label']} (trials {last.get('trials', '-')}), {last['elapsed_s']:.0f} s apart"
    ]
    for name in sorted(set(first["processes"]) | set(last["processes"])):
        a, b = first["processes"].get(name, {}), last["processes"].get(name, {})

        def shown(row: dict) -> str:
            if "rss_mb" not in row:
                return "      gone      "
            return f"{row['rss_mb']:7.1f} MB {row['threads']:3d} thr"

        restarted = " (new pid)" if a.get("pid") != b.get("pid") else ""
        lines.append(f"  {name:22s} {shown(a)}  ->  {shown(b)}{restarted}")
    if shutdown is not None:
        procs = shutdown["leaked_processes"]
        lines.append(
            f"after shutdown: {len(procs)} processes left alive"
            + "".join(f"; {p['node']} pid {p['pid']}" for p in procs)
            + f", {len(shutdown['shm_left'])} shared-memory files left"
            + f" (of {shutdown['shm_seen']} the nodes had open)"
        )
    return lines


class ResourceLog:
    """A long run's samples and shutdown reports as JSON lines, appended as they are taken, so
    that a run interrupted keeps them and the same command resumed adds its own graph's (each
    line names the graph run it belongs to: 0, 1, ... one per launch)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.run = 1 + max((line.get("graph_run", -1) for line in self.lines()), default=-1)

    def lines(self) -> list[dict]:
        if not self.path.is_file():
            return []
        out = []
        for raw in self.path.read_text().splitlines():
            try:
                out.append(json.loads(raw))
            except ValueError:
                continue  # a torn last line (a crash while writing)
        return out

    def append(self, kind: str, entry: dict) -> None:
        with self.path.open("a") as f:
            f.write(json.dumps({"graph_run": self.run, "kind": kind, **entry}) + "\n")

    def runs(self) -> list[dict]:
        """Per graph run: its samples and its shutdown report (None if it never got one)."""
        out: dict[int, dict] = {}
        for line in self.lines():
            run = out.setdefault(line["graph_run"], {"samples": [], "shutdown": None})
            entry = {k: v for k, v in line.items() if k not in ("graph_run", "kind")}
            if line.get("kind") == "shutdown":
                run["shutdown"] = entry
            else:
                run["samples"].append(entry)
        return [out[k] for k in sorted(out)]
