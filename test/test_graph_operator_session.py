"""Graph test: the operator session's loop (svip bench operator-session) on a lock-stepped cell
graph started by a GraphSession: reset_cell, plan_task, execute_plan with the plan, two
cycles; each node's resources sampled at the start and the end, and nothing left behind after
the graph is shut down."""

from __future__ import annotations

from dataclasses import replace

import pytest
from svip_planner.operator_session import OperatorSession, summary
from svip_planner.session import GraphSession, with_parameters

from svip.launch import load_graph
from svip.launch.resources import GraphResources

pytestmark = [pytest.mark.graph, pytest.mark.timeout(400)]

NODES = {"sim_bridge", "perception", "scene_graph_monitor", "policy_runner", "planner"}


def cell_graph():
    """graphs/cell.yaml without the learned services (the planner loads its models itself),
    the bridge lock-stepped with ideal perception, no node restarted."""
    spec = load_graph("graphs/cell.yaml")
    bridge = {"mode": "lockstep", "on_limit": "clip", "perception_profile": "ideal"}
    nodes = tuple(replace(n, on_exit="shutdown") for n in spec.nodes if n.name in NODES)
    return with_parameters(replace(spec, nodes=nodes), {"sim_bridge": bridge})


def test_two_operator_cycles_through_the_services(tmp_path):
    with (tmp_path / "graph.out").open("w") as output:
        session = GraphSession(cell_graph(), tmp_path / "logs", output=output)
        resources = GraphResources.of_supervisor(session.supervisor)
        try:
            session.start()
            session.wait_ready()
            loop = OperatorSession(
                session, "xyh-ood", "(DoneBiOp insert)", resources=resources, every=1
            )
            seen: list[dict] = []
            # development seeds: 7000's scene has no plan (at once), 7001's plans and runs
            cycles = loop.run([7000, 7001, 7002], minutes=30.0, max_cycles=2, on_cycle=seen.append)
        finally:
            session.close()
    assert [c["seed"] for c in cycles] == [7000, 7001] and seen == cycles
    for c in cycles:
        assert c["outcome"] in ("succeeded", "failed", "no plan"), c
        assert c["reset_s"] >= 0.0 and c["plan_s"] > 0.0 and c["cycle_s"] >= c["plan_s"]
    executed = [c for c in cycles if c["outcome"] in ("succeeded", "failed")]
    assert executed, cycles  # 7001 planned
    for c in executed:
        assert c["execute_s"] > 0.0 and c["steps_executed"] >= 1
        assert isinstance(c["referee_success"], bool)
    # samples: start, after each cycle, end; every node in each, with its memory and threads
    assert [s["label"] for s in resources.samples] == [
        "start",
        "after 1 cycles",
        "after 2 cycles",
        "end",
    ]
    for sample in (resources.samples[0], resources.samples[-1]):
        rows = sample["processes"]
        assert set(rows) >= NODES
        for name in NODES:
            assert rows[name]["rss_mb"] > 50.0 and rows[name]["threads"] > 1, (name, rows[name])
    left = resources.after_shutdown()
    assert left["leaked_processes"] == [] and left["shm_left"] == [], left


def test_the_summary_counts_outcomes_and_verdicts_the_referee_denies():
    cycles = [
        {"seed": 1, "outcome": "succeeded", "referee_success": True, "cycle_s": 20.0},
        {"seed": 2, "outcome": "succeeded", "referee_success": False, "cycle_s": 30.0},
        {"seed": 3, "outcome": "failed", "referee_success": True, "cycle_s": 40.0},
        {"seed": 4, "outcome": "no plan", "cycle_s": 1.0},
    ]
    s = summary(cycles, 91.0)
    assert s["outcomes"] == {"succeeded": 2, "failed": 1, "no plan": 1}
    assert s["referee_success"] == 2 and s["agent_verdict_wrong"] == 2
    assert s["cycle_s_median"] == 30.0 and s["cycle_s_max"] == 40.0
