"""svip.launch.resources on real child processes: what a node holds (RSS, threads) and what a
stopped graph leaves behind (a process alive, shared-memory files no one holds)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from svip.launch import shm
from svip.launch.resources import GraphResources, ResourceLog, alive, summary_lines

pytestmark = pytest.mark.timeout(60)

# a process that, on each line read, allocates and touches 200 MB, or starts 5 threads
GROWER = textwrap.dedent(
    """
    import sys, threading
    held, stop = [], threading.Event()
    print("ready", flush=True)
    for line in sys.stdin:
        if line.startswith("mem"):
            held.append(bytearray(200 * 1024 * 1024))  # zero-filled: every page touched
        else:
            for _ in range(5):
                threading.Thread(target=stop.wait, daemon=True).start()
        print("done", flush=True)
    """
)

# a node that maps a Fast DDS-like segment, holds its lock file's flock, and leaves a child of
# its own running (not inheriting the lock) in its session
NODE = textwrap.dedent(
    """
    import fcntl, mmap, os, subprocess, sys
    shm_dir, name = sys.argv[1], sys.argv[2]
    seg = open(os.path.join(shm_dir, name), "w+b")
    seg.truncate(4096)
    mapped = mmap.mmap(seg.fileno(), 4096)
    lock = open(os.path.join(shm_dir, name + "_el"), "w")
    fcntl.flock(lock, fcntl.LOCK_EX)
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    print(child.pid, flush=True)
    sys.stdin.read()
    """
)


def _step(proc: subprocess.Popen, command: str) -> None:
    proc.stdin.write(command + "\n")
    proc.stdin.flush()
    assert proc.stdout.readline().strip() == "done"


def _popen(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,  # as the supervisor starts a node
    )


def test_samples_show_a_process_growing_in_memory_and_threads():
    proc = _popen([GROWER])
    try:
        assert proc.stdout.readline().strip() == "ready"
        resources = GraphResources(lambda: {"grower": proc.pid})
        before = resources.sample("start", 0)["processes"]["grower"]
        _step(proc, "mem")
        _step(proc, "threads")
        after = resources.sample("end", 1)["processes"]
    finally:
        proc.kill()
        proc.wait()
    grown = after["grower"]
    assert grown["pid"] == before["pid"] == proc.pid
    assert grown["rss_mb"] - before["rss_mb"] > 150.0, (before, grown)
    assert grown["threads"] == before["threads"] + 5
    assert grown["fds"] >= 3
    assert after["client"]["pid"] == os.getpid()  # this process's own row
    (line,) = [x for x in summary_lines(resources.samples) if "grower" in x]
    assert "->" in line and "new pid" not in line
    # gone: the next sample says so instead of reading another process's numbers
    assert resources.sample("later")["processes"]["grower"] == {"pid": proc.pid, "gone": True}


def test_a_process_and_shared_memory_left_behind_are_found(tmp_path):
    name = "fastrtps_0123456789abcdef"
    node = _popen([NODE, str(tmp_path), name])
    grandchild = None
    try:
        grandchild = int(node.stdout.readline())
        resources = GraphResources(lambda: {"node": node.pid}, client=None, shm_dir=tmp_path)
        row = resources.sample("start", 0)["processes"]["node"]
        assert grandchild in row["children"] and row["children_rss_mb"] > 0.0
        assert name in resources.shm_seen
        # SIGKILL to the node alone: its child lives on (re-parented), its files stay
        os.kill(node.pid, signal.SIGKILL)
        node.wait()
        left = resources.after_shutdown()
        assert [(p["pid"], p["node"]) for p in left["leaked_processes"]] == [(grandchild, "node")]
        assert "time.sleep(600)" in left["leaked_processes"][0]["command"]
        assert left["shm_left"] == [name, f"{name}_el"]
        assert "1 processes left alive" in summary_lines(resources.samples, left)[-1]
        # cleaned up, nothing is reported
        os.kill(grandchild, signal.SIGKILL)
        shm.remove_stale(0.0, tmp_path, min_age_s=0.0)
        assert not _wait_gone(grandchild)
        clean = resources.after_shutdown()
        assert clean["leaked_processes"] == [] and clean["shm_left"] == []
    finally:
        node.kill()
        node.wait()
        if grandchild is not None and alive(grandchild):
            os.kill(grandchild, signal.SIGKILL)


def _wait_gone(pid: int, timeout: float = 10.0) -> bool:
    """Whether `pid` still runs after up to `timeout` s (its parent, init, reaps it)."""
    import time

    deadline = time.monotonic() + timeout
    while alive(pid) and time.monotonic() < deadline:
        time.sleep(0.02)
    return alive(pid)


def test_a_file_still_held_by_a_live_process_is_not_left_behind(tmp_path):
    name = "fastrtps_fedcba9876543210"
    node = _popen([NODE, str(tmp_path), name])
    try:
        grandchild = int(node.stdout.readline())
        resources = GraphResources(lambda: {"node": node.pid}, client=None, shm_dir=tmp_path)
        resources.sample("start")
        # the node lives (holding its lock): its files are in use, not left behind
        assert resources.after_shutdown()["shm_left"] == []
    finally:
        node.kill()
        node.wait()
        os.kill(grandchild, signal.SIGKILL)


def test_resource_log_keeps_each_graph_runs_samples(tmp_path):
    path = tmp_path / "run.resources.jsonl"
    first = ResourceLog(path)
    first.append("sample", {"label": "start", "trials": 0, "processes": {}})
    first.append("shutdown", {"leaked_processes": [], "shm_left": []})
    resumed = ResourceLog(path)  # the same command run again
    resumed.append("sample", {"label": "start", "trials": 3, "processes": {}})
    with path.open("a") as f:
        f.write('{"graph_run": 1, "kind": "sam')  # torn by a crash
    runs = ResourceLog(path).runs()
    assert [len(r["samples"]) for r in runs] == [1, 1]
    assert runs[0]["shutdown"] == {"leaked_processes": [], "shm_left": []}
    assert runs[1]["shutdown"] is None and runs[1]["samples"][0]["trials"] == 3


# On a thread of its own (another arena than the main thread's, as a node's executor threads):
# 200 blocks of 1 MB allocated and touched, the last one kept (it pins the top of the heap, so
# glibc cannot give the rest back by shrinking the heap from its end), the others freed; the
# process's RSS printed after the free, and after return_freed_memory
FREED_BUT_RESIDENT = textwrap.dedent(
    """
    import ctypes, ctypes.util, sys, threading
    from svip.launch.resources import return_freed_memory
    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    def rss_mb():
        for line in open("/proc/self/status"):
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024
    def work():
        big = libc.malloc(16 << 20)  # mmapped, then freed: glibc raises its mmap threshold
        ctypes.memset(big, 1, 16 << 20)  # to 16 MB, so the 1 MB blocks come from the arena
        libc.free(big)
        blocks = [libc.malloc(1 << 20) for _ in range(200)]
        for b in blocks:
            ctypes.memset(b, 1, 1 << 20)
        before = rss_mb()
        for b in blocks[:-1]:
            libc.free(b)
        freed = rss_mb()
        trimmed = return_freed_memory()
        print(before, freed, rss_mb(), trimmed, flush=True)
    t = threading.Thread(target=work)
    t.start()
    t.join()
    """
)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's heap")
def test_memory_freed_on_a_thread_goes_back_to_the_system_once_returned():
    out = subprocess.run(
        [sys.executable, "-c", FREED_BUT_RESIDENT], capture_output=True, text=True, timeout=30
    )
    assert out.returncode == 0, out.stderr
    before, freed, returned, trimmed = out.stdout.split()
    before, freed, returned = float(before), float(freed), float(returned)
    assert trimmed == "True"
    # the 199 MB freed stay resident until they are returned (the planner node's growth) ...
    assert freed > before - 50, (before, freed)
    # ... and return_freed_memory gives them back
    assert returned < freed - 150, (freed, returned)
