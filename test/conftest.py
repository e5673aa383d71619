"""Shared fixtures: a free ROS domain per test module, an in-process ROS client node, graphs
started through the real launcher (`svip launch`, one OS process per node)."""

from __future__ import annotations

import contextlib
import io
import os
import re
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from svip.launch import domains

ROOT = Path(__file__).resolve().parents[1]

# Before anything imports rclpy: a free domain of this host held for the session unless the
# caller chose one (svip.launch.domains), ROS logs out of $HOME.
if not os.environ.get("ROS_DOMAIN_ID", "").strip():
    os.environ["ROS_DOMAIN_ID"] = str(domains.hold_free_domain())
os.environ.setdefault("ROS_LOG_DIR", str(Path(tempfile.gettempdir()) / "svip-test-ros-log"))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


_SESSION_DOMAIN = os.environ["ROS_DOMAIN_ID"]


@pytest.fixture(scope="module", autouse=True)
def ros_domain() -> Iterator[int]:
    """Each test module on a free ROS domain of this host, held until the module ends (a
    domain no participant here uses, none another picker holds: svip.launch.domains): a graph
    of a finished module that is still shutting down, or another run's graph, can never answer
    this module's clients (one did: "more than one action server for the action
    'run_skill'")."""
    with domains.claim_free_domain() as lease:
        os.environ["ROS_DOMAIN_ID"] = str(lease.domain)
        yield lease.domain
    os.environ["ROS_DOMAIN_ID"] = _SESSION_DOMAIN


@contextlib.contextmanager
def client_node(threads: int = 2, name: str = "test_client"):
    """An rclpy node in the test process, spun by a background executor."""
    import rclpy
    from rclpy.executors import MultiThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(f"{name}_{os.getpid()}", context=context)
    executor = MultiThreadedExecutor(num_threads=threads, context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        yield node
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
        thread.join(timeout=5)


@pytest.fixture
def ros_node():
    """An rclpy node in the test process, spun by a background executor."""
    with client_node() as node:
        yield node


@pytest.fixture(scope="module")
def module_ros_node(ros_domain):
    """One client node for all the tests of a module (its clients and subscriptions are
    discovered once), on the module's ROS domain."""
    with client_node(threads=4) as node:
        yield node


def bridge_graph(name: str, perception: bool = False, **parameters) -> str:
    """A graph file of the bridge (its node file and `parameters`) and, with `perception`,
    the perception node."""
    params = ", ".join(f"{k}: {v}" for k, v in parameters.items())
    text = f"""
graph: {{name: {name}}}
nodes:
  - name: sim_bridge
    module: svip_sim_bridge.bridge_node
    params: nodes/sim_bridge.yaml
    parameters: {{{params}}}
"""
    if perception:
        text += """  - name: perception
    module: svip_perception.perception_node
    params: nodes/perception.yaml
"""
    return text


class LaunchedGraph:
    def __init__(self, process: subprocess.Popen, log_path: Path) -> None:
        self.process = process
        self.log_path = log_path

    def output(self) -> str:
        return self.log_path.read_text() if self.log_path.exists() else ""

    def node_log(self, name: str) -> str:
        """What node `name` wrote (its stdout and stderr, ROS log lines included), so far."""
        path = self.log_path.parent / "logs" / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def pid(self, name: str) -> int | None:
        """Node `name`'s process id as the launcher last started it."""
        found = re.findall(rf"\[launch\] started {name} \(\S+\) pid (\d+)", self.output())
        return int(found[-1]) if found else None

    def exits(self) -> dict[str, int]:
        """Node name -> how many times it exited while the graph ran (the launcher's lines)."""
        counts: dict[str, int] = {}
        for line in self.output().splitlines():
            if line.startswith("[launch] node ") and " exited with code " in line:
                name = line.split()[2]
                counts[name] = counts.get(name, 0) + 1
        return counts


@contextlib.contextmanager
def launched(graph_yaml: str, tmp_path: Path, *extra: str) -> Iterator[LaunchedGraph]:
    """Start `svip launch` on a graph given as YAML text; stop it with SIGINT at the end and
    check that it shut down cleanly (exit code 0)."""
    graph = tmp_path / "graph.yaml"
    graph.write_text(textwrap.dedent(graph_yaml))
    log_path = tmp_path / "launch.out"
    with log_path.open("w") as log:
        process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "svip.cli",
                "launch",
                str(graph),
                "--log-dir",
                str(tmp_path / "logs"),
                *extra,
            ],
            stdout=log,
            stderr=subprocess.STDOUT,
            cwd=ROOT,
        )
    handle = LaunchedGraph(process, log_path)
    try:
        yield handle
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
        try:
            code = process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            code = process.wait()
        print(handle.output()[-5000:])
        assert code == 0, f"svip launch exited with {code}:\n{handle.output()[-3000:]}"


class Inbox:
    """Every message of a topic, in arrival order, collected by a subscription of a test node."""

    def __init__(self, node, msg_type, topic: str, qos) -> None:
        self.messages: list = []
        self.lock = threading.Lock()
        node.create_subscription(msg_type, topic, self._add, qos)

    def _add(self, msg) -> None:
        with self.lock:
            self.messages.append(msg)

    def clear(self) -> None:
        with self.lock:
            self.messages.clear()

    def latest(self):
        with self.lock:
            return self.messages[-1] if self.messages else None

    def all(self) -> list:
        with self.lock:
            return list(self.messages)


def wait_for(predicate, timeout: float, what: str, interval: float = 0.05):
    """Poll predicate() until it returns a truthy value; fail the test with `what` on timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}")


def answered_action_client(node, action_type, name: str, probe, timeout: float = 60.0):
    """The node's one client of action `name`, proven to receive answers (prove_answers)."""
    from svip_ros.actions import LockedActionClient

    clients = node.__dict__.setdefault("_answered_action_clients", {})
    if name in clients:
        return clients[name]
    client = LockedActionClient(node, action_type, name)
    prove_answers(node, client, name, probe, timeout)
    clients[name] = client
    return client


def prove_answers(node, client, name: str, probe, timeout: float = 60.0) -> None:
    """Wait until a client of action `name` receives answers: `probe` (a goal the server
    refuses or ends at once) is sent until a goal response comes back. Fast DDS drops a
    response when the server has not matched the client's response reader within 100 ms
    (rmw_fastrtps: "client will not receive response"), which happens to a fresh client on a
    loaded machine; once matched, later responses arrive. Then the server's feedback publisher
    is waited for (the feedback topic's matching is separate from the services')."""
    if not client.wait_for_server(timeout_sec=timeout):
        pytest.fail(f"action {name} did not appear within {timeout:.0f} s")
    feedback = f"{name}/_action/feedback"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        sent = client.send_goal_async(probe)
        answered = time.monotonic() + 5.0
        while not sent.done() and time.monotonic() < answered:
            time.sleep(0.05)
        if sent.done():
            handle = sent.result()
            if handle.accepted:
                result = handle.get_result_async()
                wait_for(result.done, timeout, f"the probe's result from {name}")
            # feedback is a topic of its own, discovered apart from the request's services
            wait_for(lambda: node.count_publishers(feedback) > 0, timeout, feedback)
            return
    pytest.fail(f"action {name} never answered a goal within {timeout:.0f} s")


def action_result(client, goal, timeout: float = 60.0, feedback: list | None = None):
    """Send `goal` through `client`: (accepted, the result or None if refused), each waited
    for up to `timeout` s; the goal's feedback messages are appended to `feedback`."""
    callback = None if feedback is None else (lambda f: feedback.append(f.feedback))
    sent = client.send_goal_async(goal, feedback_callback=callback)
    handle = wait_for(lambda: sent.result() if sent.done() else None, timeout, "goal accepted")
    if not handle.accepted:
        return False, None
    result = handle.get_result_async()
    wait_for(result.done, timeout, "the goal's result")
    return True, result.result().result


SERVICE_MATCH_S = 1.0  # a fresh client waits this long before its first request (see below)


def call_resent(node, srv_type, name: str, request, timeout: float = 60.0, attempt_s: float = 5.0):
    """A service's reply, the request sent again every `attempt_s` (idempotent services only):
    a server that has just restarted drops replies to clients it has not matched yet."""
    client = node.create_client(srv_type, name)
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            if not client.wait_for_service(timeout_sec=1.0):
                continue
            future = client.call_async(request)
            attempt = time.monotonic() + attempt_s
            while not future.done() and time.monotonic() < min(attempt, deadline):
                time.sleep(0.05)
            if future.done():
                return future.result()
            client.remove_pending_request(future)
        pytest.fail(f"no reply from {name} within {timeout:.0f} s")
    finally:
        node.destroy_client(client)


def call_service(node, srv_type, name: str, request, timeout: float = 30.0):
    """Call a service from the test node (waiting for it to appear); return the response.
    The node keeps one client per service. A fresh one waits SERVICE_MATCH_S after the service
    appears before its first request: Fast DDS drops a response when the server has not yet
    matched the client's response reader (it waits 100 ms for it), as happened on a loaded
    machine to a reset_cell call through a client made for it."""
    clients = node.__dict__.setdefault("_service_clients", {})
    client = clients.get((srv_type, name))
    if client is None:
        client = node.create_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=timeout):
            node.destroy_client(client)
            pytest.fail(f"service {name} did not appear within {timeout:.0f} s")
        time.sleep(SERVICE_MATCH_S)
        clients[(srv_type, name)] = client
    elif not client.wait_for_service(timeout_sec=timeout):
        pytest.fail(f"service {name} did not appear within {timeout:.0f} s")
    future = client.call_async(request)
    wait_for(future.done, timeout, f"a reply from {name}")
    return future.result()


def svip_main(*argv: str) -> subprocess.CompletedProcess:
    """`svip ARGV...` through svip.cli.main in this process, its exit code (SystemExit's too,
    argparse's errors and --help) and what it printed, as subprocess.run would give them: for
    checks of a command's arguments and messages, where the process boundary is not what is
    tested (a fresh interpreter costs seconds of imports)."""
    from svip.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(argv))
        except SystemExit as exited:
            code = exited.code
            if not (code is None or isinstance(code, int)):  # sys.exit("message"): as Python
                print(code, file=sys.stderr)
                code = 1
    return subprocess.CompletedProcess(["svip", *argv], code or 0, out.getvalue(), err.getvalue())


@pytest.fixture(scope="module")
def one_torch_thread() -> Iterator[None]:
    """torch on one intra-op thread for a module (`pytest.mark.usefixtures`): as fast for the
    small models of the unit tests, and immune to the slow-down of spinning worker threads when
    the two cores are shared with other jobs."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
