"""Run a GraphSpec: one OS process per node, prefixed logs, clean shutdown, restart policies,
and the shared-memory files of nodes that died removed (svip.launch.shm)."""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import yaml

from svip.files import write_text_atomic
from svip.launch import shm
from svip.launch.spec import GraphSpec, NodeSpec

STATE_DIR_ENV = "SVIP_STATE_DIR"  # a node's state folder (see Supervisor._start)
# a node of a `transport: udp` graph: Fast DDS's UDP alone, with the discovery range under which
# rmw_fastrtps adds no shared memory (svip.launch.spec says why)
UDP_NODE_ENV = {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}


@dataclass
class NodeProcess:
    spec: NodeSpec
    process: subprocess.Popen | None = None
    restarts: int = 0
    exit_code: int | None = None
    readers: list[threading.Thread] = field(default_factory=list)


class Supervisor:
    """Starts every node of a graph as its own process and watches them.

    Each output line of a node is printed as `[name] line` and appended to `<log_dir>/<name>.log`.
    ROS logs go to `<log_dir>/ros` (ROS_LOG_DIR), never to the home directory. Each node has a
    state folder, `<log_dir>/state/<name>` (SVIP_STATE_DIR), that outlives its process and is
    emptied at each start of the graph. `run` supervises
    in the calling thread (`svip launch`); `watch` does it in a thread of a process that does
    other work meanwhile (GraphSession). `kill` sends a signal to one node (fault injection).
    """

    def __init__(
        self,
        spec: GraphSpec,
        log_dir: str | Path,
        env: dict[str, str] | None = None,
        output: TextIO | None = None,
    ) -> None:
        self.spec = spec
        self.log_dir = Path(log_dir)
        self.env = dict(os.environ if env is None else env)
        self.output = output or sys.stdout
        self.nodes = {n.name: NodeProcess(n) for n in spec.nodes}
        self._lock = threading.Lock()
        self._stop_requested = threading.Event()
        self.failed_node: str | None = None
        self.started_at = time.time()  # shared-memory files older than this are not ours
        self.shm_removed: list[str] = []  # every file remove_stale_shm removed

    # -- output -----------------------------------------------------------------------------
    def say(self, text: str) -> None:
        self._emit("launch", text)

    def _emit(self, prefix: str, line: str) -> None:
        with self._lock:
            self.output.write(f"[{prefix}] {line}\n")
            self.output.flush()

    def _pump(self, name: str, stream: TextIO) -> None:
        with (self.log_dir / f"{name}.log").open("a") as log:
            for line in iter(stream.readline, ""):
                line = line.rstrip("\n")
                log.write(line + "\n")
                log.flush()
                self._emit(name, line)
        stream.close()

    # -- processes --------------------------------------------------------------------------
    def _params_file(self, node: NodeSpec) -> Path:
        path = self.log_dir / "params" / f"{node.name}.yaml"
        document = {"/**": {"ros__parameters": node.parameters}}
        return write_text_atomic(path, yaml.safe_dump(document))

    def command(self, node: NodeSpec) -> list[str]:
        cmd = [sys.executable, "-u", "-m", node.module, *node.args, "--ros-args"]
        cmd += ["-r", f"__node:={node.name}"]
        if node.parameters:
            cmd += ["--params-file", str(self._params_file(node))]
        host = self.spec.hosts.get(node.host) if node.host else None
        if host is not None and host.netns:
            # `ip netns exec` execs the node in the namespace: the pid, its process group and
            # the parent-death signal stay the node's
            cmd = ["ip", "netns", "exec", host.netns, *cmd]
        return cmd

    def _start(self, proc: NodeProcess) -> None:
        env = dict(self.env)
        if self.spec.transport == "udp":  # why: svip.launch.spec
            env.update(UDP_NODE_ENV)
            if self.spec.socket_buffer_mb:
                sockets = f"UDPv4?sockets_size={self.spec.socket_buffer_mb}MB"
                env["FASTDDS_BUILTIN_TRANSPORTS"] = sockets
        env.update(self.spec.discovery_env())
        env["PYTHONUNBUFFERED"] = "1"
        # one thread per OpenMP / OpenBLAS pool unless the caller says otherwise: the graph's
        # nodes share the cores, and pools that spin waiting for each other cost more than
        # they give (docs/decisions.md, "One thread a node")
        env.setdefault("OMP_NUM_THREADS", "1")
        env["ROS_LOG_DIR"] = str(self.log_dir / "ros")
        # a folder of its own that outlives the node's process (the bridge saves the cell's
        # state there, for the node restarted after its death): anew at each start of the graph
        env[STATE_DIR_ENV] = str(self.log_dir / "state" / proc.spec.name)
        env.setdefault("ROS_HOME", str(self.log_dir / "ros"))
        proc.process = subprocess.Popen(
            self.command(proc.spec),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            start_new_session=True,  # Ctrl-C reaches the supervisor only; it forwards SIGINT
            preexec_fn=_die_with(os.getpid()),
        )
        proc.exit_code = None
        reader = threading.Thread(
            target=self._pump, args=(proc.spec.name, proc.process.stdout), daemon=True
        )
        reader.start()
        proc.readers.append(reader)
        self.say(f"started {proc.spec.name} ({proc.spec.module}) pid {proc.process.pid}")

    def start(self) -> None:
        self.started_at = time.time()
        (self.log_dir / "ros").mkdir(parents=True, exist_ok=True)
        # what the nodes of an earlier start saved is not this graph's (a fresh start)
        shutil.rmtree(self.log_dir / "state", ignore_errors=True)
        self.say(f"graph '{self.spec.name}': {len(self.nodes)} nodes, logs in {self.log_dir}")
        if self.spec.hosts:
            places = ", ".join(f"{n.name}@{n.host}" for n in self.spec.nodes)
            shown = " ".join(f"{k}={v}" for k, v in self.spec.discovery_env().items())
            self.say(f"discovery {self.spec.discovery} {shown}; {places}")
        for proc in self.nodes.values():
            self._start(proc)

    def alive(self) -> list[str]:
        return [n for n, p in self.nodes.items() if p.process and p.process.poll() is None]

    # -- supervision ------------------------------------------------------------------------
    def request_stop(self, *_args: object) -> None:
        self._stop_requested.set()

    def _handle_exit(self, proc: NodeProcess, code: int) -> bool:
        """React to a node that died; return True when the graph must shut down."""
        proc.exit_code = code
        name = proc.spec.name
        self.say(f"node {name} exited with code {code}")
        self.remove_stale_shm()
        policy = proc.spec.on_exit
        if policy == "ignore":
            return False
        if policy == "restart" and proc.restarts < self.spec.max_restarts:
            proc.restarts += 1
            self.say(f"restarting {name} ({proc.restarts}/{self.spec.max_restarts})")
            time.sleep(self.spec.restart_delay_s)
            self._start(proc)
            return False
        if policy == "restart":
            self.say(f"{name} died more than {self.spec.max_restarts} times: stopping the graph")
        else:
            self.say(f"{name} is required (on_exit: shutdown): stopping the graph")
        self.failed_node = name
        return True

    def poll(self) -> bool:
        """Check every node once; True when the graph must shut down."""
        for proc in self.nodes.values():
            if proc.process is None or proc.exit_code is not None:
                continue
            code = proc.process.poll()
            if code is not None and self._handle_exit(proc, code):
                return True
        return False

    def watch(self, stop: threading.Event, period_s: float = 0.1) -> None:
        """Apply the nodes' exit policies until `stop` is set (for a thread of its own). After a
        death that stops the graph (`failed_node` set) nothing more is restarted, but the
        thread runs on until `stop`: the nodes it restarted get SIGTERM when the thread that
        started them ends (see `_die_with`)."""
        while not stop.is_set():
            if self.failed_node is None:
                self.poll()
            stop.wait(period_s)

    def kill(self, name: str, sig: signal.Signals = signal.SIGKILL) -> int:
        """Send `sig` to node `name`'s process group; its pid (ValueError: no such node running)."""
        proc = self.nodes.get(name)
        if proc is None:
            raise ValueError(f"graph {self.spec.name}: no node {name!r} (has {sorted(self.nodes)})")
        if proc.process is None or proc.process.poll() is not None:
            raise ValueError(f"node {name} is not running")
        self.say(f"sending {sig.name} to {name} (pid {proc.process.pid})")
        _signal_group(proc.process, sig)
        return proc.process.pid

    def remove_stale_shm(self) -> None:
        """Remove the Fast DDS shared-memory files of this graph's processes that are gone."""
        removed = shm.remove_stale(self.started_at)
        self.shm_removed += removed
        if removed:
            self.say(f"removed {len(removed)} shared-memory files of exited processes")

    def run(self, duration_s: float | None = None) -> int:
        """Start, supervise until a stop request, a fatal node exit or duration_s; then stop.

        Returns 0 for a requested stop and 1 when a node's death stopped the graph.
        """
        self.start()
        deadline = None if duration_s is None else time.monotonic() + duration_s
        try:
            while not self._stop_requested.is_set():
                if self.poll():
                    break
                if deadline is not None and time.monotonic() > deadline:
                    self.say(f"ran for {duration_s:.1f} s: stopping")
                    break
                if not self.alive() and all(p.exit_code is not None for p in self.nodes.values()):
                    self.say("no node left running")
                    break
                self._stop_requested.wait(0.1)
        finally:
            self.stop()
        return 1 if self.failed_node else 0

    def stop(self) -> None:
        """SIGINT to every node, then SIGTERM after the grace period, then SIGKILL."""
        running = [p for p in self.nodes.values() if p.process and p.process.poll() is None]
        if running:
            self.say(f"stopping {', '.join(p.spec.name for p in running)}")
        for sig, wait_s in (
            (signal.SIGINT, self.spec.shutdown_timeout_s),
            (signal.SIGTERM, 3.0),
            (signal.SIGKILL, 3.0),
        ):
            running = [p for p in running if p.process.poll() is None]
            if not running:
                break
            if sig != signal.SIGINT:
                self.say(f"sending {sig.name} to {', '.join(p.spec.name for p in running)}")
            for p in running:
                _signal_group(p.process, sig)
            deadline = time.monotonic() + wait_s
            while time.monotonic() < deadline and any(p.process.poll() is None for p in running):
                time.sleep(0.05)
        for p in self.nodes.values():
            for reader in p.readers:
                reader.join(timeout=2.0)
            if p.process is not None and p.exit_code is None:
                p.exit_code = p.process.poll()
        self.remove_stale_shm()
        self.say("all nodes stopped")


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _die_with(parent: int) -> Callable[[], None]:
    """A pre-exec hook for each node: SIGINT acts as usual even when the supervisor was started
    where it is ignored (a background job of a shell without job control, nohup), and, on Linux,
    the node gets SIGTERM when the supervisor's process ends, even when it is killed with
    SIGKILL and cannot stop its nodes itself. The parent-death signal follows the thread that
    started the node: run the supervisor from a thread that lives as long as it."""

    def hook() -> None:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if sys.platform.startswith("linux"):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))
            if os.getppid() != parent:  # the supervisor went before the hook ran
                os._exit(1)

    return hook


def _signal_group(process: subprocess.Popen, sig: signal.Signals) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, sig)
