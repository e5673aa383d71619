"""Graph test: the scene graph monitor and the bag replay as separate processes (svip launch).

A freshly recorded demonstration replayed into the running monitor gives the same event-driven
sequence of scene graph structures as the offline segmentation of the same bag; sub-goals are
met, time out, or are refused as bad requests while the node keeps serving.
"""

from __future__ import annotations

import pytest
from conftest import Inbox, launched, wait_for
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from recorded_demos import record_demos

from svip.bags import read_episode
from svip.scene_graph.episodes import observations_from_episode
from svip.scene_graph.sequence import build_sequence
from svip_msgs.action import WaitForSubgoal
from svip_msgs.msg import MonitorProgress, SceneGraph
from svip_ros import conversions as conv
from svip_ros.actions import LockedActionClient
from svip_ros.qos import RELIABLE

pytestmark = [pytest.mark.graph, pytest.mark.slow]

MONITOR = """
graph: {name: monitor-test}
nodes:
  - name: scene_graph_monitor
    module: svip_perception.scene_graph_monitor
    params: nodes/scene_graph_monitor.yaml
    parameters: {max_wait_s: 10.0, publish_rate_hz: 2.0}
"""

REPLAY = """
graph: {name: replay-test}
nodes:
  - name: bag_replay
    module: svip_perception.bag_replay
    parameters: {bag: "BAG", rate: 0.0, lockstep: true}
    on_exit: ignore
"""


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return record_demos(tmp_path_factory.getbasetemp(), 2) / "episode_0000"


def send_goal(client: LockedActionClient, condition: str = "", any_change=False, timeout_s=10.0):
    """Send a sub-goal; returns the future of its result (GetResult response)."""
    goal = WaitForSubgoal.Goal(
        condition=condition, any_change=any_change, timeout_s=float(timeout_s)
    )
    accepted = client.send_goal_async(goal)
    wait_for(accepted.done, 30, f"the monitor to accept {condition or 'any change'!r}")
    handle = accepted.result()
    assert handle.accepted, f"goal {condition!r} refused"
    return handle.get_result_async()


def result_of(future, timeout: float = 30.0):
    wait_for(future.done, timeout, "a sub-goal result")
    return future.result().result


def monitor_clients(ros_node, tmp_path) -> tuple[Inbox, LockedActionClient]:
    """The monitor's progress inbox and a sub-goal client; tmp_path/replay for the replay."""
    progress = Inbox(ros_node, MonitorProgress, "scene_graph_monitor/progress", RELIABLE)
    (tmp_path / "replay").mkdir()
    return progress, LockedActionClient(ros_node, WaitForSubgoal, "wait_for_subgoal")


def replay_into_monitor(bag, folder, progress: Inbox, steps: int) -> None:
    """Replay the bag (lock-stepped) into the running monitor until it has built all `steps`
    observations and the replay has finished."""
    with launched(REPLAY.replace("BAG", str(bag)), folder) as replay:
        wait_for(
            lambda: (p := progress.latest()) is not None and p.observations == steps,
            120,
            f"the monitor to build {steps} observations",
        )
        wait_for(lambda: "replay done" in replay.output(), 30, "the replay to finish")


def structures(graphs: list[SceneGraph]) -> list[frozenset]:
    return [conv.from_scene_graph(g)[0].structure() for g in graphs]


def test_replay_gives_the_offline_sequence_and_sub_goals_are_answered(
    ros_node, tmp_path, bag
) -> None:
    expected = [
        e.graph.structure()
        for e in build_sequence(observations_from_episode(read_episode(bag))).events
    ]
    steps = read_episode(bag).num_steps
    deep = QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
    )
    graphs = Inbox(ros_node, SceneGraph, "scene_graph", deep)
    progress, client = monitor_clients(ros_node, tmp_path)
    with launched(MONITOR, tmp_path) as monitor:
        assert client.wait_for_server(timeout_sec=60), "the monitor's action server"
        # waiting before any graph exists: met later, during the replay
        inserted = send_goal(client, "(and (Contact socket peg) (AtGrasp right peg))", False, 120)
        changed = send_goal(client, any_change=True, timeout_s=120)
        # bad requests: answered with an error saying what is wrong
        for condition, any_change, timeout_s, why in (
            ("(AtGrasp right peg", False, 5.0, "unbalanced"),
            ("(Holding right peg)", False, 5.0, "unknown predicate 'Holding'"),
            ("(AtGrasp right banana)", False, 5.0, "unknown object 'banana'"),
            ("(AtGrasp peg right)", False, 5.0, "'peg' is a obj"),
            ("(AtGrasp right peg)", False, -1.0, "timeout_s must be finite and >= 0"),
            ("(AtGrasp right peg)", True, 5.0, "not both"),
            ("", False, 5.0, "empty condition"),
        ):
            bad = result_of(send_goal(client, condition, any_change, timeout_s))
            assert not bad.success and not bad.timed_out
            assert bad.message.startswith("bad request") and why in bad.message, bad.message
        # a deadline that passes: the left gripper never holds the peg
        late = result_of(send_goal(client, "(AtGrasp left peg)", False, 1.0))
        assert late.timed_out and not late.success and "deadline passed" in late.message
        assert 0.9 < late.elapsed_s < 5.0
        assert not inserted.done() and not changed.done()

        replay_into_monitor(bag, tmp_path / "replay", progress, steps)

        done = result_of(inserted)
        assert done.success and "holds" in done.message, done.message
        met_in = conv.from_scene_graph(done.graph)[0].structure()
        assert ("peg", "socket", "Contact") in met_in
        first_change = result_of(changed)
        assert first_change.success and first_change.graph.sequence == 1

        # the published sequence: one graph per change, in order, as offline
        wait_for(lambda: len({g.sequence for g in graphs.all()}) >= len(expected), 30, "graphs")
        by_sequence: dict[int, SceneGraph] = {}
        for g in graphs.all():
            by_sequence.setdefault(g.sequence, g)
        assert sorted(by_sequence) == list(range(1, len(by_sequence) + 1))
        live = structures([by_sequence[s] for s in sorted(by_sequence)])
        assert len(live) == len(expected)
        assert live == expected

        # still serving after all that: holds at once, and checked with a zero deadline
        now = result_of(send_goal(client, "(and (not (AtPose peg)) (AtConf left))", False, 0.0))
        assert now.success, now.message
        assert "rejected" not in monitor.output()
