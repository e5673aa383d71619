"""The parts of the node-fault handling that need no graph: which shared-memory files a dead
process left (real flocks held by a real process), the fault benchmark's draws, counts and
report, and the supervisor applying restart policies from a thread of its own."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
from conftest import wait_for

from svip.benchmarks.faults import (
    FaultSettings,
    FaultTally,
    NodeFault,
    Strike,
    classify,
    step_kind,
    write_report,
)
from svip.config import ConfigError
from svip.launch import LaunchError, Supervisor, load_graph
from svip.launch.shm import remove_stale, stale_files

HOLDER = textwrap.dedent(
    """
    import fcntl, sys, time
    files = [open(p, "rb") for p in sys.argv[1:]]
    for f in files:
        fcntl.flock(f, fcntl.LOCK_EX)
    print("locked", flush=True)
    time.sleep(60)
    """
)


def test_only_the_files_of_a_process_that_is_gone_are_stale(tmp_path: Path) -> None:
    since = time.time() - 1.0
    names = ["fastrtps_0123456789abcdef", "fastrtps_port7411", "fastrtps_fedcba9876543210"]
    for name in names:
        (tmp_path / name).write_bytes(b"\0" * 64)
        (tmp_path / f"{name}_el").touch()
    (tmp_path / "sem.fastrtps_port7411_mutex").touch()
    (tmp_path / "fastrtps_port9999").touch()  # no lock file: nothing tells whose it is
    (tmp_path / "unrelated_el").touch()
    locks = [str(tmp_path / f"{n}_el") for n in names[:2]]
    # the third one's owner: this process (a lock of its own open file is held too)
    mine = open(tmp_path / f"{names[2]}_el", "rb")  # noqa: SIM115
    import fcntl

    fcntl.flock(mine, fcntl.LOCK_EX)
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, *locks], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert stale_files(since, tmp_path, min_age_s=0.0) == []  # every owner alive
        # too young to judge, too old to be ours: never taken
        assert stale_files(time.time() + 60, tmp_path, min_age_s=0.0) == []
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=10)
        assert stale_files(since, tmp_path, min_age_s=3600.0) == []
        stale = {p.name for p in stale_files(since, tmp_path, min_age_s=0.0)}
        assert stale == {
            "fastrtps_0123456789abcdef",
            "fastrtps_0123456789abcdef_el",
            "fastrtps_port7411",
            "fastrtps_port7411_el",
            "sem.fastrtps_port7411_mutex",
        }
        removed = remove_stale(since, tmp_path, min_age_s=0.0)
        assert set(removed) == stale
        left = {p.name for p in tmp_path.iterdir()}
        assert left == {names[2], f"{names[2]}_el", "fastrtps_port9999", "unrelated_el"}
    finally:
        mine.close()
        if holder.poll() is None:
            holder.kill()
            holder.wait()


def fault(during: str = "primitive") -> NodeFault:
    return NodeFault("perception", during, (0.2, 1.5), (1, 4))


def test_a_strike_is_drawn_from_the_seed_and_the_node() -> None:
    a, b = Strike.draw(fault(), 910000), Strike.draw(fault(), 910000)
    assert a == b and 1 <= a.first_step <= 4 and 0.2 <= a.delay_s <= 1.5
    others = {Strike.draw(fault(), s) for s in range(910000, 910020)}
    assert len(others) > 10  # seeds differ
    other_node = Strike.draw(NodeFault("planner", "primitive", (0.2, 1.5), (1, 4)), 910000)
    assert other_node.delay_s != a.delay_s


def test_a_strike_is_due_at_the_first_step_of_its_kind_from_its_index() -> None:
    strike = Strike("policy_runner", "learned", 2, 1.0)
    assert not strike.due(1, "insert")  # before the drawn index
    assert not strike.due(3, "pick(left,socket)")  # a primitive
    assert strike.due(6, "insert")
    assert Strike("planner", "any", 0, 0.5).due(0, "transit(left)")
    assert Strike("sim_bridge", "primitive", 0, 0.5).due(0, "transit(left)")
    assert step_kind("transfer(right,peg)") == "primitive" and step_kind("handoff") == "learned"


def test_outcomes_are_counted_and_reported_with_exactly_the_keys(tmp_path: Path) -> None:
    assert classify(False, True, True) == "hung"
    assert classify(True, True, True) == "succeeded"
    assert classify(True, True, False) == "failed_cleanly"  # a claim the referee denies
    assert classify(True, False, False) == "failed_cleanly"
    tally = FaultTally("scene_graph_monitor")
    for outcome in ("succeeded", "succeeded", "failed_cleanly", "hung"):
        tally.add(outcome)
    with pytest.raises(ValueError, match="outcome"):
        tally.add("exploded")
    assert "trials   4  succeeded   2 (50 %)" in tally.summary()
    path = write_report(tmp_path / "f.json", "node", 910000, "xyh-ood", [tally])
    document = json.loads(path.read_text())
    (entry,) = document["faults"]
    assert set(entry) == {"node", "trials", "succeeded", "failed_cleanly", "hung"}
    assert entry == {"node": "scene_graph_monitor", "trials": 4, "succeeded": 2,
                     "failed_cleanly": 1, "hung": 1}  # fmt: skip
    control = FaultTally("no fault")
    control.add("succeeded")
    path = write_report(tmp_path / "f.json", "node", 910000, "xyh-ood", [tally], control)
    document = json.loads(path.read_text())
    assert len(document["faults"]) == 1 and document["control"]["succeeded"] == 1


def test_the_shipped_fault_settings_load_and_bad_ones_name_the_entry(tmp_path: Path) -> None:
    settings = FaultSettings.load()
    assert {f.node for f in settings.nodes} == {
        "perception", "scene_graph_monitor", "policy_runner", "sim_bridge", "planner",
    }  # fmt: skip
    assert settings.fault("policy_runner").during == "learned"
    with pytest.raises(ValueError, match="no fault for node 'moon'"):
        settings.fault("moon")
    good = (Path(__file__).resolve().parents[1] / "config" / "faults.yaml").read_text()
    for old, new, message in (
        ("during: learned", "during: later", "node.policy_runner: during"),
        ("delay_s: [0.5, 2.5]", "delay_s: [2.5, 0.5]", "policy_runner.delay_s"),
        ("hang_after_s", "hang_s", "unknown keys"),
    ):
        bad = tmp_path / "faults.yaml"
        bad.write_text(good.replace(old, new))
        with pytest.raises(ConfigError, match=message):
            FaultSettings.load(str(bad))


WORKER = textwrap.dedent(
    """
    import os, time
    print("up", os.environ.get("FASTDDS_BUILTIN_TRANSPORTS"), flush=True)
    while True:
        time.sleep(0.05)
    """
)


def test_a_graph_names_its_transport(tmp_path: Path) -> None:
    graph = tmp_path / "graph.yaml"
    graph.write_text("graph: {transport: pigeons}\nnodes: [{name: a, module: m}]\n")
    with pytest.raises(LaunchError, match="transport must be one of"):
        load_graph(graph)
    graph.write_text("graph: {transport: shared_memory}\nnodes: [{name: a, module: m}]\n")
    assert load_graph(graph).transport == "shared_memory"


def test_a_watching_supervisor_restarts_a_killed_node(tmp_path: Path) -> None:
    (tmp_path / "idle_mod.py").write_text(WORKER)
    env = dict(os.environ)
    env["PYTHONPATH"] = f"{tmp_path}{os.pathsep}{env.get('PYTHONPATH', '')}"
    graph = tmp_path / "graph.yaml"
    graph.write_text(
        "graph: {restart_delay_s: 0.1, max_restarts: 1}\n"
        "nodes:\n"
        "  - {name: keeper, module: idle_mod, on_exit: restart}\n"
        "  - {name: vital, module: idle_mod}\n"
    )
    out = io.StringIO()
    sup = Supervisor(load_graph(graph), tmp_path / "logs", env=env, output=out)
    stop = threading.Event()
    sup.start()
    # nodes restarted by the watch die with its thread: it runs until stop
    watcher = threading.Thread(target=sup.watch, args=(stop,), daemon=True)
    watcher.start()
    try:
        # a `transport: udp` graph (the default): its nodes' DDS data never in shared memory
        wait_for(lambda: "[keeper] up UDPv4" in out.getvalue(), 30, "keeper up, on UDP")
        first = sup.kill("keeper")

        def restarted() -> bool:
            p = sup.nodes["keeper"].process
            return p.pid != first and p.poll() is None

        wait_for(restarted, 30, "keeper restarted")
        assert sup.failed_node is None and sorted(sup.alive()) == ["keeper", "vital"]
        wait_for(lambda: out.getvalue().count("[keeper] up") == 2, 30, "the restarted keeper up")
        with pytest.raises(ValueError, match="no node 'ghost'"):
            sup.kill("ghost")
        sup.kill("vital")  # on_exit: shutdown
        wait_for(lambda: sup.failed_node == "vital", 30, "the graph to give up on vital")
        assert "vital is required (on_exit: shutdown)" in out.getvalue()
    finally:
        stop.set()
        watcher.join(timeout=5)
        sup.stop()
    assert sup.alive() == []


def test_a_bridge_back_at_step_zero_is_another_episode_by_its_token(ros_node) -> None:
    """RosCell follows the cell's episode: a status of the same setup and seed with a clock that
    went on is the same one; one whose token changed (a bridge restarted before the plan's first
    step had moved its clock: step 0 again) is another, and under a held episode it ends the run."""
    from svip_planner.ros_cell import CellLost, RosCell, RosCellSettings

    from svip_msgs.srv import GetCellStatus

    cell = RosCell(ros_node, RosCellSettings())

    def reply(steps: int, token: str) -> GetCellStatus.Response:
        return GetCellStatus.Response(
            success=True, setup="id", seed=0, control_steps=steps, time=steps * 0.02, episode=token
        )

    cell._check_episode(reply(0, "a"))
    cell.hold_episode()
    cell._check_episode(reply(0, "a"))  # the same: nothing moved yet
    cell._check_episode(reply(5, "a"))  # the same, later
    with pytest.raises(CellLost, match="episode changed under the plan"):
        cell._check_episode(reply(5, "b"))
    cell.hold_episode(False)
    cell._check_episode(reply(0, "c"))  # not held: followed
    assert cell.episode[4] == "c" and cell.joints is None  # what was perceived is forgotten


def test_a_bridge_back_with_the_episodes_state_lets_the_held_plan_go_on(ros_node) -> None:
    """A bridge that restored the episode's state reports its token as `<token>+<n>`: under a
    held episode that is the same episode (no CellLost), what was perceived is forgotten and the
    restart is counted (a trajectory in flight then fails its step); a token of its own is
    another episode, as before."""
    from svip_planner.ros_cell import CellLost, RosCell, RosCellSettings, episode_token

    from svip_msgs.srv import GetCellStatus

    assert episode_token("a1b2") == ("a1b2", 0) and episode_token("a1b2+3") == ("a1b2", 3)
    cell = RosCell(ros_node, RosCellSettings())

    def reply(steps: int, token: str, seed: int = 0) -> GetCellStatus.Response:
        return GetCellStatus.Response(
            success=True, setup="id", seed=seed, control_steps=steps, time=steps * 0.02,
            episode=token,
        )  # fmt: skip

    cell._check_episode(reply(10, "a"))
    cell.hold_episode()
    cell.joints = (0.2, None)
    cell._check_episode(reply(16, "a+1"), unanswered=2)  # came back with its state
    assert cell.bridge_restarts == 1 and cell.joints is None
    cell._check_episode(reply(20, "a+1"))  # the same episode from then on
    cell._check_episode(reply(30, "a+2"))
    assert cell.bridge_restarts == 2
    with pytest.raises(CellLost, match="came back in a new episode"):
        cell._check_episode(reply(0, "b"), unanswered=1)  # restarted at its start state
    cell.hold_episode(False)
    cell._check_episode(reply(0, "c"))
    with pytest.raises(CellLost):  # another seed is another episode, whatever the token
        cell.hold_episode()
        cell._check_episode(reply(40, "c+1", seed=5))
