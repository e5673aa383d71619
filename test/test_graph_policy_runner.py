"""Graph test: the policy runner (svip_policy.policy_runner) as its own process started by
`svip launch`, over a tiny policy fitted here; the test node plays the cell (joint_states,
labelled perception/points) and the scene graph monitor, and counts the actions it receives."""

from __future__ import annotations

import copy
import threading
import time

import numpy as np
import pytest
from conftest import action_result, answered_action_client, launched, wait_for
from rclpy.qos import HistoryPolicy, QoSProfile
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64MultiArray

from svip.cell.objects import object_registry
from svip.learning.checkpoint import make_manifest, save_checkpoint
from svip.learning.fitting import fit_policy, learning_config
from svip.learning.policy_data import PolicyEpisode
from svip_msgs.action import RunSkill
from svip_msgs.srv import GetCellStatus
from svip_ros import conversions as conv
from svip_ros.qos import COMMAND, RELIABLE, SENSOR

pytestmark = pytest.mark.graph

START = np.array([0.0, -0.96, 1.16, 0.0, -0.3, 0.0, 1.0] * 2)


def box(centre, n: int, rng) -> np.ndarray:
    return np.asarray(centre) + rng.uniform(-1, 1, (n, 3)) * [0.06, 0.01, 0.01]


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    folder = tmp_path_factory.mktemp("models")
    rng = np.random.default_rng(0)
    episodes = []
    for _ in range(2):
        t = np.linspace(0, 1, 40)[:, None]
        proprio = START + 0.1 * t
        clouds = np.stack(
            [np.stack([box([0.1, 0.5, 0.1], 64, rng), box([-0.1, 0.5, 0.1], 64, rng)]) for _ in t]
        )
        episodes.append(PolicyEpisode(proprio, proprio + 0.01, clouds))
    section = copy.deepcopy(learning_config()["policy"])
    section["train"]["quick"].update(steps=5, warmup=1)
    fitted = fit_policy(episodes, section, quick=True, progress=False)
    save_checkpoint(folder / "policy.pt", fitted.model, make_manifest("test", 0, "synthetic"))
    spec = f"""
    graph: {{name: runner-test}}
    nodes:
      - name: policy_runner
        module: svip_policy.policy_runner
        params: nodes/policy_runner.yaml
        parameters: {{models_dir: "{folder}", threads: 1, max_joint_age_s: 30.0}}
    """
    # max_joint_age_s: the runner stops when joint_states are silent that long (a lost bridge);
    # the test's fake cell publishes from a thread, which a loaded 2-core machine can starve for
    # 2 s (a clean-clone run: "joint_states silent for 2.1 s ... stopped after 6 actions")
    with launched(spec, tmp_path_factory.mktemp("graph")) as handle:
        yield handle


class FakeCell:
    """Publishes joint states and a labelled scene cloud at 50 Hz, the cloud's frame stamped
    `lag` seconds before the joint state beside it (`frozen`: every joint state, and the
    cloud, stamped then: a lock-stepped cell that does not step); counts received actions."""

    def __init__(self, node) -> None:
        rng = np.random.default_rng(1)
        points = np.concatenate([box([0.1, 0.5, 0.1], 80, rng), box([-0.1, 0.5, 0.1], 80, rng)])
        objects = object_registry()
        labels = np.repeat([objects.label_of("peg"), objects.label_of("socket")], 80)
        self.cloud = conv.cloud(points, labels, conv.header(0.0))
        self.joints = node.create_publisher(type(conv.cell_joint_state(0.0, START)), "joint_states",
                                            RELIABLE)  # fmt: skip
        self.points = node.create_publisher(PointCloud2, "perception/points", SENSOR)
        self.actions: list[list[float]] = []
        self.sent = 0  # rounds of a joint state and a cloud published
        self.lag = 0.0
        self.frozen: float | None = None
        self.lock = threading.Lock()
        # The count must see every action: the reader keeps far more than the runner's COMMAND
        # depth (50), so a test executor starved for a second on a loaded machine (as in a
        # clean-clone run beside two evaluations: 1 s of 50 Hz actions overwritten) loses none.
        deep = QoSProfile(
            reliability=COMMAND.reliability, history=HistoryPolicy.KEEP_LAST, depth=2000
        )
        self.action_sub = node.create_subscription(
            Float64MultiArray, "action", self.on_action, deep
        )
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.loop, daemon=True)
        self.thread.start()

    def wait_matched(self) -> None:
        """Until the runner subscribes to the cell's topics and publishes actions to it."""
        wait_for(
            lambda: (
                self.joints.get_subscription_count() > 0
                and self.points.get_subscription_count() > 0
                and self.action_sub.get_publisher_count() > 0
            ),
            60,
            "the runner's subscriptions",
        )
        # then a few of each sent to the matched readers (joint states reliable), not a sleep
        sent = self.sent
        wait_for(lambda: self.sent >= sent + 5, 30, "joint states and clouds sent once matched")

    def on_action(self, msg) -> None:
        with self.lock:
            self.actions.append(list(msg.data))

    def count(self) -> int:
        with self.lock:
            return len(self.actions)

    def loop(self) -> None:
        while not self.stop.is_set():
            now = time.time() % 1000 if self.frozen is None else self.frozen
            self.joints.publish(conv.cell_joint_state(now, START))
            self.cloud.header.stamp = conv.to_stamp(now - self.lag)
            self.points.publish(self.cloud)
            self.sent += 1
            time.sleep(0.02)


def run_goal(node, goal: RunSkill.Goal, timeout: float = 60.0):
    """Send a goal through the node's one run_skill client (a new client's feedback subscription
    may not be matched yet when the runner's first feedback goes out)."""
    probe = RunSkill.Goal(skill="no_such_skill", timeout_s=0.5)  # aborted at once
    client = answered_action_client(node, RunSkill, "run_skill", probe)
    feedback = []
    accepted, result = action_result(client, goal, timeout, feedback)
    assert accepted
    return result, feedback


def test_actions_stream_at_the_rate_until_the_deadline(ros_node, graph) -> None:
    cell = FakeCell(ros_node)
    try:
        cell.wait_matched()
        run_goal(ros_node, RunSkill.Goal(skill="insert", timeout_s=0.5))  # matches feedback
        result, feedback = run_goal(ros_node, RunSkill.Goal(skill="insert", timeout_s=2.0))
        assert result.timed_out and not result.success and result.reason == "deadline"
        # the deadline ends the run: no earlier, and it does end (a chunk's inference running
        # past the deadline ends it late: 11.7 s with 1 action on a loaded clean-clone run, so
        # how late is no test's business); never faster than 50 Hz over the run, whose deadline
        # moves on by its waits for fresh inputs (max_wait_s: 137 actions in 3.09 s, 1.1 s of
        # it waited, on a loaded clean-clone run)
        assert 1.9 < result.elapsed_s < 60.0
        assert 0 < result.steps <= 50.0 * result.elapsed_s + 5, (result.steps, result.elapsed_s)
        wait_for(lambda: cell.count() >= result.steps, 30, "all actions delivered")
        assert all(len(a) == 14 and np.all(np.isfinite(a)) for a in cell.actions)
        assert feedback and feedback[-1].steps <= result.steps, (result.steps, result.elapsed_s)
        print(f"runner: {result.steps} actions in {result.elapsed_s:.2f} s")
    finally:
        cell.stop.set()
        cell.thread.join()


def test_the_monitors_report_of_the_effect_stops_the_run(ros_node, graph) -> None:
    """The test node plays the scene graph monitor: it is asked for the skill's effect,
    (DoneBiOp insert), and reports it seen 1.5 s later; the runner stops there. It plays the
    bridge's get_cell_status too, which the runner must never ask (no simulator truth)."""
    from rclpy.action import ActionServer
    from rclpy.callback_groups import ReentrantCallbackGroup

    from svip_msgs.action import WaitForSubgoal

    cell = FakeCell(ros_node)
    asked: list[str] = []
    status_calls: list[float] = []

    def monitor(goal_handle):
        asked.append(goal_handle.request.condition)
        end = time.monotonic() + 1.5
        while time.monotonic() < end and not goal_handle.is_cancel_requested:
            time.sleep(0.01)  # the monitor's own wait for the effect, not a test's sleep
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
            return WaitForSubgoal.Result(success=False, message="canceled")
        goal_handle.succeed()
        return WaitForSubgoal.Result(success=True, message="holds")

    server = ActionServer(ros_node, WaitForSubgoal, "wait_for_subgoal", execute_callback=monitor,
                          callback_group=ReentrantCallbackGroup())  # fmt: skip
    service = ros_node.create_service(
        GetCellStatus, "get_cell_status", lambda _q, r: status_calls.append(1.0) or r
    )
    try:
        cell.wait_matched()
        # the goal's own timeout is far beyond the report's 1.5 s: one chunk's inference took
        # ~10 s on a loaded 2-core machine (see the deadline test)
        result, _ = run_goal(ros_node, RunSkill.Goal(skill="insert", timeout_s=40.0, seed=3), 90)
        assert result.success and result.reason == "subgoal", result.message
        assert asked == ["(DoneBiOp insert)"]
        # stopped by the monitor's report, before the goal's own timeout
        assert not result.timed_out and result.steps > 0
        assert result.elapsed_s < 40.0
        assert not status_calls  # never asked the cell whether the task succeeded
        bad, _ = run_goal(ros_node, RunSkill.Goal(skill="juggling", timeout_s=1.0))
        assert not bad.success and "unknown skill" in bad.message
        bad, _ = run_goal(ros_node, RunSkill.Goal(skill="insert", timeout_s=-1.0))
        assert not bad.success and "timeout_s" in bad.message
    finally:
        server.destroy()
        ros_node.destroy_service(service)
        cell.stop.set()
        cell.thread.join()


class FeedbackHook(list):
    """The run's feedback, calling `hook` with each message as it comes."""

    def __init__(self, hook) -> None:
        super().__init__()
        self.hook = hook

    def append(self, item) -> None:
        super().append(item)
        self.hook(item)


def test_each_action_waits_for_its_steps_joint_state_and_a_fresh_view(ros_node, graph) -> None:
    """An action is computed from a joint state newer than the last action's, with a view no
    more than max_view_age_s (0.18 s of the cell's clock) older: while either is missing the
    runner sends nothing and its deadline moves on; once both come it acts. Through the
    lock-stepped graph the runner's ticks read one joint state twice and acted on views a
    median 0.16 s old, and the peg came to the pin stopping on the way (docs/decisions.md,
    "The graph's insertion, stepped and watched as in process")."""
    cell = FakeCell(ros_node)
    seen: dict[str, int] = {}  # the run's actions (its feedback's count) when each phase ended

    def on_feedback(msg) -> None:
        # 0-1.5 s: the cell does not step (one joint state); 1.5-3 s: it steps, every view
        # half a second old; then as it should be (the goal's own deadline is 1.0 s)
        if "frozen" not in seen and msg.elapsed_s >= 1.5:
            seen["frozen"] = msg.steps
            cell.lag, cell.frozen = 0.5, None
        elif "frozen" in seen and "stale" not in seen and msg.elapsed_s >= 3.0:
            seen["stale"] = msg.steps
            cell.lag = 0.0

    try:
        cell.wait_matched()
        run_goal(ros_node, RunSkill.Goal(skill="insert", timeout_s=0.5))  # matches feedback
        cell.frozen = time.time() % 1000
        wait_for(lambda: cell.sent >= 5, 30, "the frozen cell's joint states")
        feedback = FeedbackHook(on_feedback)
        probe = RunSkill.Goal(skill="no_such_skill", timeout_s=0.5)
        client = answered_action_client(ros_node, RunSkill, "run_skill", probe)
        accepted, result = action_result(
            client, RunSkill.Goal(skill="insert", timeout_s=1.0), 60, feedback
        )
        assert accepted and "stale" in seen, (seen, result.message)
        # one action per joint state: the frozen one's, and one of before it still on its way
        # (the count of sent ones is not of delivered ones); without the rule ~75 in 1.5 s
        assert 1 <= seen["frozen"] <= 2, f"{seen['frozen']} actions from one joint state"
        assert seen["stale"] == seen["frozen"], "actions went out from a stale view"
        assert result.reason == "deadline" and result.steps > seen["stale"]
        assert "joint state" in result.message and "view" in result.message, result.message
        assert result.elapsed_s >= 3.0
        print(f"runner: {result.message} in {result.elapsed_s:.2f} s")
    finally:
        cell.stop.set()
        cell.thread.join()
