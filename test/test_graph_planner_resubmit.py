"""Graph test: the planner SIGKILLed while execute_plan runs (issue #13 item 3), through a
GraphSession (as the main job and `svip eval --ros` run it): the launcher restarts it, the
session sends the same goal again once, the restarted planner plans from the scene as it sees
it then, and the call ends with the second goal's result, saying so; with resubmits 0 the call
ends at once naming the planner's death. Killed while its pick runs, the restarted planner's
executive goes on from its predecessor's held record (svip.execution.held_record): the object
picked is held at its grasp, not planned from as perceived in the gripper (on dev seed 7001
under the realistic profile that left no plan within 60 s)."""

from __future__ import annotations

import re
import threading
import time
from dataclasses import replace

import pytest
from svip_planner.session import GraphSession, PlannerLost, with_parameters

from svip.launch import load_graph

pytestmark = [pytest.mark.graph, pytest.mark.timeout(900)]

NODES = {"sim_bridge", "perception", "scene_graph_monitor", "policy_runner", "planner"}
SEED = 7001  # a development seed whose insertion plans and runs


def cell_graph():
    """graphs/cell.yaml without the learned services (the planner loads its models itself),
    the bridge lock-stepped with ideal perception, every node restarted when it dies."""
    spec = load_graph("graphs/cell.yaml")
    bridge = {"mode": "lockstep", "on_limit": "clip", "perception_profile": "ideal"}
    nodes = tuple(replace(n, on_exit="restart") for n in spec.nodes if n.name in NODES)
    spec = replace(spec, nodes=nodes, restart_delay_s=0.2)
    return with_parameters(spec, {"sim_bridge": bridge})


class KillPlanner:
    """Feedback that SIGKILLs the planner `delay_s` into the first step executed, once."""

    def __init__(self, session: GraphSession, delay_s: float) -> None:
        self.session, self.delay_s = session, delay_s
        self.killed_pid: int | None = None
        self.after: list[str] = []
        self.timer: threading.Thread | None = None

    def __call__(self, f) -> None:
        if self.killed_pid is not None:
            self.after.append(f"{f.status} {f.message}")
        if f.status == "executing" and self.timer is None:
            self.timer = threading.Timer(self.delay_s, self.kill)
            self.timer.start()

    def kill(self) -> None:
        self.killed_pid = self.session.supervisor.kill("planner")


class KillDuringPick(KillPlanner):
    """Feedback that SIGKILLs the planner while the bridge runs the first pick's trajectory
    (its arm busy, asked of the bridge), or, if that ran before it was seen, once the monitor
    has confirmed the pick; `how` says which."""

    def __init__(self, session: GraphSession) -> None:
        super().__init__(session, 0.0)
        self.how = ""

    def __call__(self, f) -> None:
        if self.killed_pid is not None:
            self.after.append(f"{f.status} {f.message}")
        elif f.status == "executing" and f.message.startswith("pick(") and self.timer is None:
            arm = f.message[len("pick(") :].split(",")[0]
            self.timer = threading.Thread(target=self.kill_when_busy, args=(arm,), daemon=True)
            self.timer.start()
        elif f.status == "confirmed" and self.timer is not None and self.how == "":
            self.how = "after the pick's confirmation"
            self.kill()

    def kill_when_busy(self, arm: str) -> None:
        deadline = time.monotonic() + 60.0
        while self.how == "" and time.monotonic() < deadline:
            if arm in self.session.status().busy_arms and self.how == "":
                self.how = "while the pick's trajectory ran"
                self.kill()


def test_the_goal_is_sent_again_to_the_restarted_planner(tmp_path):
    with (tmp_path / "graph.out").open("w") as output:
        session = GraphSession(cell_graph(), tmp_path / "logs", output=output, timeout_s=180)
        try:
            session.start()
            session.wait_serving()
            assert session.reset("xyh-ood", SEED).success
            killer = KillPlanner(session, 0.5)
            started = time.monotonic()
            result = session.execute("(DoneBiOp insert)", SEED, killer, timeout=700)
            took = time.monotonic() - started
            verdict = session.judge("(DoneBiOp insert)")
            print(f"{took:.0f} s: {result.success} {result.message}; referee {verdict.reason}")
            print(killer.after)
            assert killer.killed_pid is not None
            assert session.pid("planner") not in (None, killer.killed_pid)
            assert "sent again once after the planner's death" in result.message
            # the restarted planner took the goal and planned from the scene as it saw it (a
            # plan, or none from where the dead planner's motion left the arms: said so)
            assert any(s.startswith("planning") for s in killer.after), killer.after
            if result.success:  # a success it claims, the referee grants
                assert verdict.trial_success, verdict.reason

            # killed during the pick: the pick runs on, and the restarted planner's executive
            # holds what it took at the grasp of the record, its plan going on from there
            assert session.reset("xyh-ood", SEED).success
            killer = KillDuringPick(session)
            result = session.execute("(DoneBiOp insert)", SEED, killer, timeout=700)
            verdict = session.judge("(DoneBiOp insert)")
            print(f"killed {killer.how}: {result.success} {result.message}; {verdict.reason}")
            print(killer.after)
            assert killer.killed_pid is not None and killer.how
            assert "sent again once after the planner's death" in result.message
            plans = [s for s in killer.after if s.startswith("planning plan: ")]
            assert plans, killer.after
            # the object is held: the first plan of the restarted planner picks it no more
            assert not plans[0].split()[2].startswith("pick("), plans
            if result.success:
                assert verdict.trial_success, verdict.reason

            # no resubmission: the call ends at once naming the planner's death
            session.resubmits = 0
            assert session.reset("xyh-ood", SEED).success
            killer = KillPlanner(session, 0.5)
            with pytest.raises(PlannerLost, match=r"the planner exited .* its goal is lost"):
                session.execute("(DoneBiOp insert)", SEED, killer, timeout=700)
            assert killer.killed_pid is not None
        finally:
            session.close()
    log = (tmp_path / "graph.out").read_text()
    assert "sending it again to the restarted planner (1 of 1)" in log
    restored = re.findall(r"restored the held record of episode \w+: (.*)", log)
    assert any(
        re.search(r"(socket|peg)( held by (left|right) at the grasp|: the (left|right) "
                  r"gripper closed on it and it is lifted: held)", line)
        for line in restored
    ), restored  # fmt: skip
