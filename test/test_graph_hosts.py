"""Graph test: the graph over three hosts, each a Linux network namespace of this machine
(svip.launch.netns: its own bridge and addresses, multicast off on every interface, so
discovery works by unicast or not at all). Skipped, with the reason, where namespaces cannot
be made (not root, no `ip netns`).

- config/graphs/cell_hosts.yaml as shipped (static peers), its hosts moved onto the lab: the
  main job runs in the planner's namespace and starts every node in its host's namespace
  through the launcher (`ip netns exec`); the bridge, perception, monitor and runner in
  `cell`, the learned services in `models`, the planner (learned_models: service) and the
  main job's client in `planner`. It plans the insertion through the services and executes
  it across the three, over DDS (one plan, no replans). Each node is seen running in its
  host's namespace.
- the Fast DDS discovery server (`discovery: server`, the server on `planner`): the bridge on
  `cell`, the feasibility service on `models`; the README's example client, run in `planner`,
  gets a feasibility reply for the arms' joint states; a client there without
  ROS_DISCOVERY_SERVER finds nothing.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml
from conftest import ROOT, launched

from svip.launch import load_graph
from svip.launch.netns import NetnsLab, why_not

pytestmark = [
    pytest.mark.graph,
    pytest.mark.skipif(why_not() is not None, reason=f"no network namespaces: {why_not()}"),
]

HOSTS = ("cell", "models", "planner")
EXAMPLES = ROOT / "docs" / "examples"
MAIN_JOB_S = 600  # a generous bound on the whole main job (about 30 s on an idle machine)


@pytest.fixture
def lab():
    with NetnsLab(HOSTS) as made:
        yield made
    # leaving the with ended whatever still ran in the namespaces and deleted them
    left = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert made.tag not in left, left


def on_lab(graph: dict, lab: NetnsLab) -> dict:
    """The graph with its hosts moved onto the lab's namespaces and addresses."""
    graph = dict(graph)
    graph["hosts"] = {
        name: {"address": lab.hosts[name].address, "netns": lab.hosts[name].netns}
        for name in graph["hosts"]
    }
    return graph


class Placement:
    """Which node runs in which of the lab's namespaces, sampled while the graph runs: the
    `__node:=NAME` of each process found there."""

    def __init__(self, lab: NetnsLab) -> None:
        self.lab = lab
        self.seen: dict[str, set[str]] = {name: set() for name in lab.hosts}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self) -> None:
        while not self._stop.is_set():
            for name, host in self.lab.hosts.items():
                pids = subprocess.run(
                    ["ip", "netns", "pids", host.netns], capture_output=True, text=True
                ).stdout.split()
                for pid in pids:
                    try:
                        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
                    except OSError:
                        continue
                    nodes = [a[8:].decode() for a in argv if a.startswith(b"__node:=")]
                    self.seen[name].update(nodes)
            self._stop.wait(0.5)

    def __enter__(self) -> Placement:
        self._thread.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=10)


def test_a_lab_is_hosts_apart_and_leaves_nothing_behind() -> None:
    """Two hosts reach each other by their addresses (the namespace the lab was made from has
    none of them); closing the lab ends what runs in it, even what ignores SIGTERM, and
    deletes its namespaces."""
    # a UDP echo on host b (it ignores SIGTERM), asked from host a
    probe = (
        "import socket, sys; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); "
        "s.settimeout(3); s.sendto(b'ping', (sys.argv[1], 9)); print(s.recvfrom(16)[0].decode())"
    )
    echo = (
        "import signal, socket, sys; signal.signal(signal.SIGTERM, signal.SIG_IGN); "
        "s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind((sys.argv[1], 9)); "
        "print('up', flush=True)\n"
        "while True:\n    data, peer = s.recvfrom(16); s.sendto(data, peer)"
    )
    with NetnsLab(("a", "b")) as made:
        b = made.hosts["b"].address
        server = subprocess.Popen(
            [*made.exec_prefix("b"), sys.executable, "-c", echo, b],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert server.stdout.readline().strip() == "up"
        there = subprocess.run(
            [*made.exec_prefix("a"), sys.executable, "-c", probe, b], capture_output=True, text=True
        )
        assert there.stdout.strip() == "ping", there  # from host a to host b's address
        here = subprocess.run(["ip", "-o", "addr"], capture_output=True, text=True).stdout
        assert made.subnet not in here  # the machine's own namespace got no address of the lab
        made.close(grace_s=1.0)
        assert server.wait(timeout=10) != 0 and made.pids() == []
        names = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        assert made.tag not in names, names


def test_the_main_job_executes_the_insertion_across_three_hosts(lab, tmp_path) -> None:
    shipped = load_graph("graphs/cell_hosts.yaml")
    assert shipped.discovery == "static_peers"
    graph = on_lab(
        yaml.safe_load((ROOT / "config" / "graphs" / "cell_hosts.yaml").read_text()), lab
    )
    # one plan, no replans: what crosses the hosts is the same in a replan (and it takes time)
    executive = yaml.safe_load((ROOT / "config" / "executive.yaml").read_text())
    (tmp_path / "executive.yaml").write_text(yaml.safe_dump({**executive, "max_replans": 0}))
    planner = next(n for n in graph["nodes"] if n["name"] == "planner")
    planner["parameters"] = {
        **planner["parameters"],
        "executive_config": str(tmp_path / "executive.yaml"),
        # a generous wall-clock deadline for the monitor's reports: at load 22 a pick's
        # AtGrasp came later than the shipped 5 s and the run ended there
        "subgoal_timeout_s": 30.0,
    }
    path = tmp_path / "cell_hosts.yaml"
    path.write_text(yaml.safe_dump(graph))
    out = tmp_path / "main"
    command = [sys.executable, "-m", "svip_planner.main_job", "--graph", str(path)]
    command += ["--out", str(out), "--timeout", "180"]
    with Placement(lab) as placement, (tmp_path / "main.out").open("w") as log:
        main = subprocess.Popen(
            [*lab.exec_prefix("planner"), *command],
            stdout=log, stderr=subprocess.STDOUT, cwd=ROOT, env=dict(os.environ),
        )  # fmt: skip
        try:
            code = main.wait(timeout=MAIN_JOB_S)
        except subprocess.TimeoutExpired:
            main.kill()
            code = main.wait()
    printed = (tmp_path / "main.out").read_text()
    print(printed[-6000:])
    expected = {name: {n.name for n in shipped.nodes if n.host == name} for name in HOSTS}
    assert {k: v & expected[k] for k, v in placement.seen.items()} == expected, placement.seen
    # the planner planned through the services on `models` (it has no models of its own)
    planned = [line for line in printed.splitlines() if "plan_task (DoneBiOp insert)" in line]
    assert planned and " steps in " in planned[0], printed[-3000:]
    logs = next((out / "logs").iterdir())
    assert "switching learned (service)" in (logs / "planner.log").read_text()
    # executed across them: the plan's steps run on `cell`, the monitor there confirming them
    # to the planner; the outcome reported, the robot's and the referee's
    assert "confirmed  1/" in printed and "executing  2/" in printed, printed[-3000:]
    assert "[main] outcome, as the robot saw it:" in printed, printed[-3000:]
    robot_success = "as the robot saw it: SUCCESS" in printed
    if robot_success:  # never a success the referee denies
        assert "evaluation only): SUCCESS" in printed, printed[-3000:]
    assert code == (0 if robot_success else 1), printed[-3000:]
    assert "graph stopped: " in printed and "planner 0" in printed


def run_example(lab: NetnsLab, script: str, *args: str, env: dict[str, str]) -> str:
    """A README example client run in the planner's namespace: its output (exit 0 asserted)."""
    run = subprocess.run(
        [*lab.exec_prefix("planner"), sys.executable, str(EXAMPLES / script), *args],
        capture_output=True, text=True, env=env, cwd=ROOT, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, f"{script}: {run.stdout[-2000:]}\n{run.stderr[-2000:]}"
    return run.stdout


def test_a_discovery_server_serves_the_learned_services_across_hosts(lab, tmp_path) -> None:
    cell = yaml.safe_load((ROOT / "config" / "graphs" / "cell_hosts.yaml").read_text())
    wanted = {"sim_bridge", "feasibility"}
    graph = on_lab(cell, lab)
    graph["graph"] = {
        "name": "hosts-server-test",
        "discovery": "server",
        "discovery_server": {"host": "planner"},
    }
    graph["nodes"] = [n for n in cell["nodes"] if n["name"] in wanted]
    bridge = next(n for n in graph["nodes"] if n["name"] == "sim_bridge")
    bridge["parameters"] = {"mode": "lockstep", "on_limit": "clip", "setup": "xyh-ood", "seed": 3}
    spec = load_graph_text(graph, tmp_path)
    server = f"{lab.hosts['planner'].address}:11811"
    assert spec.discovery_env() == {"ROS_DISCOVERY_SERVER": server}
    with launched(yaml.safe_dump(graph), tmp_path) as handle:
        env = {**os.environ, **spec.discovery_env()}
        reply = run_example(lab, "check_feasibility.py", env=env)
        assert "success: True" in reply, reply
        # without the server's address a client finds none of the graph's nodes, even one that
        # tries multicast (SUBNET): they announce themselves to the server alone
        alone = {k: v for k, v in env.items() if k != "ROS_DISCOVERY_SERVER"}
        alone["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
        run = subprocess.run(
            [*lab.exec_prefix("planner"), sys.executable, str(EXAMPLES / "get_cell_status.py"),
             "--timeout", "5"],
            capture_output=True, text=True, env=alone, cwd=ROOT, timeout=120,
        )  # fmt: skip
        assert run.returncode == 1 and "no service get_cell_status" in run.stderr, run
        assert f"UDPv4:[{lab.hosts['planner'].address}]:11811" in handle.node_log(
            "discovery_server"
        )
    started = handle.output()
    assert "discovery_server@planner" in started and "sim_bridge@cell" in started, started


def load_graph_text(graph: dict, tmp_path: Path):
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(graph))
    return load_graph(path)
