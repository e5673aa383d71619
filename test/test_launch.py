"""The launcher: graph-file validation and process supervision (processes are real)."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from conftest import wait_for

from svip.launch import LaunchError, Supervisor, load_graph

WORKER = textwrap.dedent(
    """
    import signal, sys, time
    mode = sys.argv[1]
    if mode == "stubborn":
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        # inside the try: a SIGINT sent once the hello is seen ends it cleanly
        print("hello from", mode, "args", sys.argv[2:], flush=True)
        if mode == "crash":
            sys.exit(3)
        while True:
            time.sleep(0.05)
    except KeyboardInterrupt:
        print("clean exit", flush=True)
    """
)


@pytest.fixture
def worker_env(tmp_path: Path) -> dict[str, str]:
    (tmp_path / "worker_mod.py").write_text(WORKER)
    env = dict(os.environ)
    env["PYTHONPATH"] = f"{tmp_path}{os.pathsep}{env.get('PYTHONPATH', '')}"
    return env


def said(out: io.StringIO, line: str, times: int = 1, timeout: float = 60.0) -> None:
    """Until the supervisor's output holds `line` `times` times: a worker prints its hello once
    its SIGINT handling is set (ignored, or KeyboardInterrupt caught)."""
    wait_for(lambda: out.getvalue().count(line) >= times, timeout, f"{times} x {line!r}")


def write_graph(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "graph.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def test_graph_file_parses_parameters_and_overrides(tmp_path: Path) -> None:
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters: {a: 1, b: x}\nnode_a:\n  ros__parameters: {b: y}\n")
    graph = write_graph(
        tmp_path,
        f"""
        graph: {{name: demo, max_restarts: 2}}
        nodes:
          - {{name: node_a, module: pkg.mod, params: {params}, parameters: {{c: 2.5}}}}
          - {{name: node_b, module: pkg.other, on_exit: restart}}
        """,
    )
    spec = load_graph(graph)
    assert spec.name == "demo" and spec.max_restarts == 2
    assert spec.nodes[0].parameters == {"a": 1, "b": "y", "c": 2.5}
    assert spec.nodes[1].on_exit == "restart"


HOSTS = "hosts: {a: {address: 10.0.0.1}, b: {address: 10.0.0.2, netns: ns-b}}\n"
NODES = "nodes: [{name: n, module: m, host: a}]"


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("nodes: []", "non-empty list"),
        ("nodes: [{name: a, module: m}, {name: a, module: n}]", "unique"),
        ("nodes: [{name: 1bad, module: m}]", "ROS node name"),
        ("nodes: [{name: a, module: 'not a module'}]", "Python module path"),
        ("nodes: [{name: a, module: m, on_exit: explode}]", "on_exit"),
        ("nodes: [{name: a, module: m, colour: red}]", "unknown keys"),
        ("nodes: [{name: a, module: m, params: missing.yaml}]", "not found"),
        ("nodes: [", "not valid YAML"),
        ("nodes: [{name: a, module: m, host: cell}]", "there is no 'hosts'"),
        ("graph: {discovery: static_peers}\nnodes: [{name: a, module: m}]", "needs a 'hosts'"),
        (f"{HOSTS}nodes: [{{name: a, module: m}}]", "node a has no 'host'"),
        (f"{HOSTS}nodes: [{{name: a, module: m, host: moon}}]", "no host 'moon'"),
        (f"{HOSTS}graph: {{discovery: mdns}}\n{NODES}", "graph.discovery must be one of"),
        (f"{HOSTS}graph: {{discovery: server}}\n{NODES}", "needs graph.discovery_server"),
        (
            f"{HOSTS}graph: {{discovery: server, discovery_server: {{host: b, port: 0}}}}\n{NODES}",
            "bad entry",
        ),
        ("hosts: {a: {address: 10.0.0.1}, b: {address: 10.0.0.1}}\n" + NODES, "share the addr"),
        ("hosts: {a: {address: 'two words'}}\n" + NODES, "'address' must be"),
        ("hosts: {a: {address: 10.0.0.1, port: 5}}\n" + NODES, "unknown keys"),
        ("graph: {socket_buffer_mb: 0}\nnodes: [{name: a, module: m}]", "socket_buffer_mb"),
        (
            "graph: {transport: shared_memory, socket_buffer_mb: 4}\nnodes: [{name: a, module: m}]",
            "with transport udp",
        ),
    ],
)
def test_bad_graph_files_are_rejected_with_a_clear_error(
    tmp_path: Path, body: str, message: str
) -> None:
    with pytest.raises(LaunchError, match=message):
        load_graph(write_graph(tmp_path, body))


def test_nodes_are_placed_on_hosts_and_discover_each_other_alike(tmp_path: Path) -> None:
    graph = write_graph(
        tmp_path,
        """
        graph: {name: two, discovery: server, discovery_server: {host: b, port: 11900}}
        hosts: {a: {address: 10.0.0.1}, b: {address: 10.0.0.2, netns: ns-b}}
        nodes:
          - {name: here, module: pkg.here, host: b}
          - {name: there, module: pkg.there, host: a}
        """,
    )
    spec = load_graph(graph)
    # the launcher's discovery server comes first, on its host, restarted when it dies
    assert [(n.name, n.host) for n in spec.nodes] == [
        ("discovery_server", "b"), ("here", "b"), ("there", "a"),
    ]  # fmt: skip
    assert spec.nodes[0].args == ("--address", "10.0.0.2", "--port", "11900")
    assert spec.discovery_env() == {"ROS_DISCOVERY_SERVER": "10.0.0.2:11900"}
    # a machine's nodes are started there: by default only a namespace's nodes are started
    with pytest.raises(LaunchError, match=r"machines \['a'\]"):
        spec.on_hosts()
    with pytest.raises(LaunchError, match="no host"):
        spec.on_hosts(["c"])
    local = spec.on_hosts(["b"])
    assert [n.name for n in local.nodes] == ["discovery_server", "here"]
    assert local.discovery_env() == spec.discovery_env()  # every part of the graph alike
    supervisor = Supervisor(local, tmp_path / "logs")
    command = supervisor.command(local.nodes[1])
    assert command[:4] == ["ip", "netns", "exec", "ns-b"] and "__node:=here" in command
    there = supervisor.command(spec.nodes[2])
    assert there[0] == sys.executable  # a machine's node is run as is, on it
    peers = load_graph(
        write_graph(
            tmp_path,
            """
            graph: {discovery: static_peers}
            hosts: {a: {address: 10.0.0.1}, b: {address: 'fd00::2'}}
            nodes: [{name: n, module: m, host: a}]
            """,
        )
    )
    assert peers.discovery_env() == {"ROS_STATIC_PEERS": "10.0.0.1;fd00::2"}
    with pytest.raises(LaunchError, match="no hosts section"):
        load_graph(write_graph(tmp_path, "nodes: [{name: n, module: m}]")).on_hosts(["a"])


def test_nodes_get_the_graphs_discovery_and_socket_buffers(tmp_path: Path, worker_env) -> None:
    (tmp_path / "env_mod.py").write_text(
        "import os\n"
        "names = 'ROS_STATIC_PEERS FASTDDS_BUILTIN_TRANSPORTS ROS_AUTOMATIC_DISCOVERY_RANGE'\n"
        "for k in names.split():\n"
        "    print(k, os.environ.get(k), flush=True)\n"
    )
    graph = write_graph(
        tmp_path,
        """
        graph: {discovery: static_peers, socket_buffer_mb: 4, on_node_exit: ignore}
        hosts: {a: {address: 10.0.0.1}, b: {address: 10.0.0.2}}
        nodes: [{name: n, module: env_mod, host: a}]
        """,
    )
    out = io.StringIO()
    sup = Supervisor(load_graph(graph).on_hosts(["a"]), tmp_path / "logs", worker_env, out)
    sup.start()
    deadline = time.monotonic() + 60
    while sup.alive() and time.monotonic() < deadline:
        time.sleep(0.05)
    sup.stop()
    text = out.getvalue()
    assert "[n] ROS_STATIC_PEERS 10.0.0.1;10.0.0.2" in text, text
    assert "[n] FASTDDS_BUILTIN_TRANSPORTS UDPv4?sockets_size=4MB" in text, text
    assert "[n] ROS_AUTOMATIC_DISCOVERY_RANGE SUBNET" in text, text  # udp: no shared memory


def test_logs_are_prefixed_and_sigint_stops_everything(tmp_path: Path, worker_env) -> None:
    graph = write_graph(
        tmp_path,
        """
        nodes:
          - {name: alpha, module: worker_mod, args: [idle]}
          - {name: beta, module: worker_mod, args: [idle]}
        """,
    )
    out = io.StringIO()
    sup = Supervisor(load_graph(graph), tmp_path / "logs", env=worker_env, output=out)
    sup.start()
    said(out, "hello from idle", times=2)
    assert sorted(sup.alive()) == ["alpha", "beta"]
    sup.stop()
    text = out.getvalue()
    assert "[alpha] hello from idle" in text and "[beta] hello from idle" in text
    assert "[alpha] clean exit" in text and "[beta] clean exit" in text
    assert sup.alive() == []
    assert (tmp_path / "logs" / "alpha.log").read_text().startswith("hello from idle")
    # parameters-free nodes get the node-name remap as ROS arguments
    assert "'--ros-args', '-r', '__node:=alpha'" in text


def test_sigint_stops_nodes_started_where_it_is_ignored(tmp_path: Path, worker_env) -> None:
    # a launcher started as a background job of a shell without job control (or under nohup)
    # inherits SIGINT ignored; its nodes must still stop cleanly on SIGINT
    graph = write_graph(tmp_path, "nodes: [{name: alpha, module: worker_mod, args: [idle]}]")
    out = io.StringIO()
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        sup = Supervisor(load_graph(graph), tmp_path / "logs", env=worker_env, output=out)
        sup.start()
    finally:
        signal.signal(signal.SIGINT, before)
    said(out, "[alpha] hello from idle")
    sup.stop()
    assert "[alpha] clean exit" in out.getvalue() and "SIGTERM" not in out.getvalue()


def test_node_ignoring_sigint_is_terminated(tmp_path: Path, worker_env) -> None:
    graph = write_graph(
        tmp_path,
        """
        graph: {shutdown_timeout_s: 0.5}
        nodes: [{name: mule, module: worker_mod, args: [stubborn]}]
        """,
    )
    out = io.StringIO()
    sup = Supervisor(load_graph(graph), tmp_path / "logs", env=worker_env, output=out)
    sup.start()
    said(out, "[mule] hello from stubborn")  # SIGINT ignored from here on
    sup.stop()
    assert sup.alive() == []
    assert "sending SIGTERM to mule" in out.getvalue()


def test_restart_policy_restarts_then_gives_up(tmp_path: Path, worker_env) -> None:
    graph = write_graph(
        tmp_path,
        """
        graph: {max_restarts: 2, restart_delay_s: 0.1}
        nodes:
          - {name: flaky, module: worker_mod, args: [crash], on_exit: restart}
          - {name: steady, module: worker_mod, args: [idle]}
        """,
    )
    out = io.StringIO()
    sup = Supervisor(load_graph(graph), tmp_path / "logs", env=worker_env, output=out)
    code = sup.run(duration_s=30)
    text = out.getvalue()
    assert code == 1 and sup.failed_node == "flaky"
    assert text.count("node flaky exited with code 3") == 3
    assert "restarting flaky (2/2)" in text
    assert "[steady] clean exit" in text


def test_ignore_policy_keeps_the_graph_running(tmp_path: Path, worker_env) -> None:
    graph = write_graph(
        tmp_path,
        """
        nodes:
          - {name: oneshot, module: worker_mod, args: [crash], on_exit: ignore}
          - {name: steady, module: worker_mod, args: [idle]}
        """,
    )
    out = io.StringIO()
    sup = Supervisor(load_graph(graph), tmp_path / "logs", env=worker_env, output=out)
    assert sup.run(duration_s=2.0) == 0
    assert "node oneshot exited with code 3" in out.getvalue()
    assert "ran for 2.0 s" in out.getvalue()


def launch_idle_node(tmp_path: Path, worker_env) -> subprocess.Popen:
    """`svip launch` of a one-node graph (node alpha, idle), output piped."""
    graph = write_graph(tmp_path, "nodes: [{name: alpha, module: worker_mod, args: [idle]}]")
    return subprocess.Popen(
        [sys.executable, "-m", "svip.cli", "launch", str(graph), "--log-dir", str(tmp_path / "l")],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=worker_env,
    )


def test_cli_stops_cleanly_on_sigterm(tmp_path: Path, worker_env) -> None:
    proc = launch_idle_node(tmp_path, worker_env)
    before = until_hello(proc)
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=20)
    out = before + out
    assert proc.returncode == 0, out
    assert "[alpha] clean exit" in out and "all nodes stopped" in out


def until_hello(proc: subprocess.Popen) -> str:
    """The launcher's output lines up to its node's hello (the node handles SIGINT then)."""
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if "hello from idle" in line:
            return "".join(lines)
    pytest.fail("the launcher ended before its node said hello:\n" + "".join(lines))


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    # a zombie whose parent (now init) has not reaped it yet counts as gone
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(")")[-1].split()[0] == "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="parent-death signal is Linux's")
def test_nodes_do_not_outlive_a_killed_launcher(tmp_path: Path, worker_env) -> None:
    proc = launch_idle_node(tmp_path, worker_env)
    node = None
    for line in proc.stdout:
        if "started alpha" in line:
            node = int(line.rsplit("pid", 1)[1])
        if "hello from idle" in line:
            break
    assert node is not None and not _gone(node)
    proc.kill()  # SIGKILL: the launcher cannot stop its nodes itself
    proc.wait(timeout=10)
    deadline = time.monotonic() + 10
    while not _gone(node) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _gone(node), f"node pid {node} outlived its killed launcher"


def test_cli_reports_a_bad_graph_file(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "svip.cli", "launch", str(tmp_path / "nope.yaml")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2
    assert "configuration file not found" in result.stdout
