"""Graph fuzz test (issue #13, item 2): property-based requests (hypothesis) against every
service, action and subscribed topic of the cell's nodes, each node its own process started by
`svip launch` and reached over DDS from a client in the test process.

The graph is config/graphs/cell.yaml with the bridge lock-stepped (nothing moves unless a
command is accepted), its learned services (switching conditions and feasibility) on the
shipped checkpoints. Every request must get an answer that says what was wrong: a service
reply or an action result with success false and a message naming it, or, for a topic, the
node's logged reason (the bridge's ~/rejected). A good request is still served after each
barrage, no node dies, and no command beyond the joint or velocity limits reaches the arms:
every /command the bridge publishes is checked against the model's joint ranges, and each
action it accepts against the velocity limit from the one before.

Hypothesis runs derandomized (the same examples every run) without shrinking. The counts
(requests, answers, refusals per interface; node processes that died) are printed by the last
test and written to fuzz_counts.txt in pytest's temporary folder.
"""

from __future__ import annotations

import functools
import itertools
import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import pytest
import yaml
from builtin_interfaces.msg import Duration, Time
from conftest import (
    ROOT,
    Inbox,
    LaunchedGraph,
    action_result,
    answered_action_client,
    call_service,
    client_node,
    launched,
    prove_answers,
    wait_for,
)
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import CameraInfo, Image, JointState, PointCloud2, PointField
from std_msgs.msg import Float64MultiArray, Header, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from svip.cell.setups import SETUP_NAMES as SETUPS
from svip.perception.render import MAX_PICTURE_SIDE
from svip.seeds import MAX_SEED
from svip_msgs.action import ExecutePlan, RunSkill, WaitForSubgoal
from svip_msgs.msg import DetectedObject, DetectedObjects, Plan, PlanStep
from svip_msgs.srv import (
    CheckFeasibility,
    GetCellStatus,
    GetSwitchingCondition,
    JudgeTrial,
    PlanTask,
    ResetCell,
    SaveSnapshot,
)
from svip_ros import conversions as conv
from svip_ros.actions import LockedActionClient
from svip_ros.qos import COMMAND, RELIABLE, SENSOR

pytestmark = [pytest.mark.graph]

EXAMPLES = 30  # requests per interface (a few dozen)
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: a failure is reported as found
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

NAN, INF = math.nan, math.inf
CAMERAS = (
    "left_pillar",
    "right_pillar",
    "top",
    "angle",
    "front_close",
    "left_wrist",
    "right_wrist",
)
TEXT = st.text(st.characters(codec="utf-8", exclude_characters="\x00"), max_size=24)
IDENT = st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,11}", fullmatch=True)
INT64 = st.one_of(
    st.integers(-(2**63), 2**63 - 1), st.sampled_from([-1, 0, MAX_SEED, MAX_SEED + 1, 2**63 - 1])
)
ODD = st.sampled_from([NAN, INF, -INF, -1.0, -1e-9, 1e308, -1e308])
START = [0.0, -0.96, 1.16, 0.0, -0.3, 0.0]  # an arm's start pose (config/cell.yaml)
HUGE_STAMP = 50_000  # seconds: stamps of fuzzed inputs, never paired with the bridge's frames

# -- the graphs ---------------------------------------------------------------------------


def cell_graph() -> str:
    """config/graphs/cell.yaml, its bridge lock-stepped."""
    spec = yaml.safe_load((ROOT / "config" / "graphs" / "cell.yaml").read_text())
    spec["graph"]["name"] = "fuzz-cell"
    for node in spec["nodes"]:
        if node["name"] == "sim_bridge":
            node["parameters"] = {**node.get("parameters", {}), "mode": "lockstep"}
    return yaml.safe_dump(spec)


@dataclass
class Graphs:
    cell: LaunchedGraph

    def log(self, node: str) -> str:
        return self.cell.node_log(node)

    def exits(self) -> dict[str, int]:
        return self.cell.exits()


@pytest.fixture(scope="module")
def graphs(tmp_path_factory):
    """config/graphs/cell.yaml, the learned services among its nodes."""
    with launched(cell_graph(), tmp_path_factory.mktemp("cell")) as cell:
        yield Graphs(cell)


# -- the counts ---------------------------------------------------------------------------


@dataclass
class Row:
    node: str
    requests: int = 0
    answers: int = 0  # replies, results, or a logged reason (topics)
    refused: int = 0  # answers that said what was wrong


@dataclass
class Tally:
    rows: dict[str, Row] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def request(self, interface: str, node: str) -> None:
        with self.lock:
            self.rows.setdefault(interface, Row(node)).requests += 1

    def answer(self, interface: str, refused: bool) -> None:
        with self.lock:
            row = self.rows[interface]
            row.answers += 1
            row.refused += int(refused)

    def table(self, exits: dict[str, int]) -> str:
        head = f"{'interface':<52} {'requests':>8} {'answers':>8} {'refused':>8} {'crashes':>8}"
        lines = [head, "-" * len(head)]
        for name, row in self.rows.items():
            crashes = sum(exits.values()) if row.node == "*" else exits.get(row.node, 0)
            lines.append(
                f"{name:<52} {row.requests:>8} {row.answers:>8} {row.refused:>8} {crashes:>8}"
            )
        total = [sum(getattr(r, k) for r in self.rows.values()) for k in ("requests", "answers")]
        refused = sum(r.refused for r in self.rows.values())
        lines.append("-" * len(head))
        lines.append(
            f"{'total':<52} {total[0]:>8} {total[1]:>8} {refused:>8} {sum(exits.values()):>8}"
        )
        return "\n".join(lines)


@pytest.fixture(scope="module")
def tally() -> Tally:
    return Tally()


def served(tally: Tally, interface: str, node: str, ask, refused) -> object:
    """Count one request and its answer: `ask()` returns the answer (None: none came),
    `refused(answer)` whether it said something was wrong."""
    tally.request(interface, node)
    answer = ask()
    if answer is not None:
        tally.answer(interface, bool(refused(answer)))
    return answer


def ask(node, tally: Tally, interface: str, srv, name: str, request, timeout: float = 30.0):
    """One service request, counted under `interface` (named by its node first); the reply."""
    return served(
        tally,
        interface,
        interface.split()[0],
        lambda: call_service(node, srv, name, request, timeout),
        lambda reply: not reply.success,
    )


def says(message: str, expected: tuple[str, ...]) -> bool:
    """The message names one of `expected` (any message at all for an empty tuple)."""
    return bool(message) and (not expected or any(e in message for e in expected))


def check_answer(goal: str, served_well: bool, refused: bool, message: str, expected) -> None:
    """A goal's answer: `expected` None (well formed) must be served well; () (any text)
    served, or refused with a message; else refused, the message naming one of `expected`."""
    if expected is None:
        assert served_well, (goal[:80], message)
    elif expected == ():
        assert message or not refused, goal[:80]
    else:
        assert refused and says(message, expected), (goal[:80], message)


DEEP_GOAL = ("(" * 3000 + "DoneBiOp insert" + ")" * 3000, ("nest",))  # recursed in repr()


# -- goals: well formed, or wrong in a way the answer must name ----------------------------

BREAKS = (
    lambda g: g[:-1],
    lambda g: g + ")",
    lambda g: ")" + g,
    lambda g: "(" + g,
    lambda g: g[1:],
    lambda g: g + g,
)
SYNTAX = ("unbalanced", "expected")
KNOWN_WORDS = {
    "and",
    "not",
    "insert",
    "left",
    "right",
    "peg",
    "socket",
    "pole",
    "table",
    "bin",
    "pad",
    "DoneBiOp",
    "On",
    "In",
    "AtGrasp",
    "AtPose",
    "AtConf",
    "HandEmpty",
    "Contact",
    "CanMove",
    "PickedBy",
    "Graspable",
    "OtherArm",
    "Stackable",
    "Container",
    "Conf",
    "Pose",
    "Grasp",
    "GraspTraj",
    "Kin",
    "GraspConf",
}
FRESH = IDENT.filter(lambda s: s not in KNOWN_WORDS)


def goal_cases(valid: list[str], unknown_object, fixed: list[tuple[str, tuple | None]]):
    """(goal text, what a refusal must name); None: well formed, it must be served. `valid`
    are atoms the interface knows, unknown_object(name) an atom naming an unknown object."""
    return st.one_of(
        st.sampled_from(valid).map(lambda g: (g, None)),
        st.tuples(st.sampled_from(valid), st.integers(2, 300)).map(
            lambda t: (f"(and {' '.join([t[0]] * t[1])})", None)
        ),
        FRESH.map(lambda p: (f"({p} peg)", (p,))),
        FRESH.map(lambda o: (unknown_object(o), (o,))),
        FRESH.map(lambda s: (f"(DoneBiOp {s})", (s,))),
        st.tuples(st.sampled_from(valid), st.sampled_from(BREAKS)).map(
            lambda t: (t[1](t[0]), SYNTAX)
        ),
        st.integers(2, 5000).map(lambda n: ("(" * n + "DoneBiOp insert" + ")" * n, ("nest",))),
        st.sampled_from(fixed),
        TEXT.map(lambda s: (s, ())),
    )


COMMON_BAD = [
    ("()", ("expected an atom",)),
    ("(not (not (DoneBiOp insert)))", ("double negation",)),
    ("(not)", ("not",)),
    (";", ("expected",)),
    ("(DoneBiOp insert) ; a comment", None),
]


# -- the bridge's services ----------------------------------------------------------------


def status(node) -> GetCellStatus.Response:
    reply = call_service(node, GetCellStatus, "get_cell_status", GetCellStatus.Request())
    assert reply.success, reply.message
    return reply


def reset(node, setup: str = "id", seed: int = 0) -> None:
    reply = call_service(node, ResetCell, "reset_cell", ResetCell.Request(setup=setup, seed=seed))
    assert reply.success, reply.message


def test_reset_cell(module_ros_node, graphs, tally) -> None:
    node = module_ros_node

    @FUZZ
    @given(
        setup=st.one_of(
            st.sampled_from(SETUPS),
            st.sampled_from(["", " id", "ID", "id\n", "moon", "x" * 10000]),
            TEXT,
        ),
        seed=st.one_of(st.integers(0, 1000), INT64),
    )
    @example(setup="id", seed=-1)  # @example: cases always tried (the bugs found among them)
    def fuzz(setup: str, seed: int) -> None:
        request = ResetCell.Request(setup=setup, seed=seed)
        reply = ask(node, tally, "sim_bridge reset_cell (srv)", ResetCell, "reset_cell", request)
        if setup not in SETUPS:
            assert not reply.success and "setup" in reply.message, (setup[:40], reply.message)
        elif seed < 0:
            assert not reply.success and "seed" in reply.message, (seed, reply.message)
        else:
            assert reply.success and setup in reply.message, reply.message

    fuzz()
    reset(node, "id", 0)  # still serving
    assert status(node).setup == "id"


def test_save_snapshot(module_ros_node, graphs, tally, tmp_path) -> None:
    node = module_ros_node
    (tmp_path / "folder.png").mkdir()
    paths = {
        "good": str(tmp_path / "snap.png"),
        "deep": str(tmp_path / "a" / "b" / "snap.png"),
        "empty": "",
        "suffix": str(tmp_path / "snap.jpg"),
        "folder": str(tmp_path / "folder.png"),
        "proc": "/proc/self/no/snap.png",
    }
    expected = {"empty": "empty path", "suffix": ".png", "folder": "write", "proc": "write"}

    @FUZZ
    @given(
        path=st.sampled_from(sorted(paths)),
        camera=st.one_of(st.sampled_from(["", "top", "angle"]), st.sampled_from(["nocam", "7"])),
        width=st.one_of(st.integers(0, 48), st.sampled_from([4097, 100_000, 2**32 - 1])),
        height=st.one_of(st.integers(0, 48), st.sampled_from([4097, 2**31])),
    )
    @example(path="good", camera="", width=100_000, height=0)
    @example(path="folder", camera="", width=0, height=0)
    def fuzz(path: str, camera: str, width: int, height: int) -> None:
        request = SaveSnapshot.Request(path=paths[path], camera=camera, width=width, height=height)
        reply = ask(
            node, tally, "sim_bridge save_snapshot (srv)", SaveSnapshot, "save_snapshot", request
        )
        if path in ("empty", "suffix"):
            assert not reply.success and expected[path] in reply.message, reply.message
        elif camera not in ("", *CAMERAS):
            assert not reply.success and "camera" in reply.message, reply.message
        elif max(width, height) > MAX_PICTURE_SIDE:
            assert not reply.success and "picture size" in reply.message, reply.message
        elif path in expected:
            assert not reply.success and expected[path] in reply.message, reply.message
        else:
            assert reply.success and "wrote" in reply.message, reply.message

    fuzz()
    good = SaveSnapshot.Request(path=str(tmp_path / "after.png"), width=32, height=24)
    reply = call_service(node, SaveSnapshot, "save_snapshot", good)
    assert reply.success and (tmp_path / "after.png").stat().st_size > 0, reply.message


REFEREE_VALID = ["(DoneBiOp insert)", "(On peg table)", "(not (DoneBiOp insert))"]
REFEREE_BAD = [
    *COMMON_BAD,
    ("", None),
    ("(and)", ("empty conjunction",)),  # refused, as the planner refuses it
    ("(On ?x table)", ("?x",)),
]
REGIONS = st.one_of(
    st.just("pad:0.1,0.5,0.05,0.05"),
    st.sampled_from(["", ":", "pad", "pad:1,2", "pad:nan,0,1,1", "pad:0,0,-1,1", "pad:inf,0,1,1"]),
    TEXT,
)


def test_judge_trial(module_ros_node, graphs, tally) -> None:
    """Goals and regions for the referee, on a trial just reset (nothing done yet)."""
    node = module_ros_node
    reset(node, "id", 0)

    @FUZZ
    @given(
        goal=goal_cases(REFEREE_VALID, lambda o: f"(On {o} table)", REFEREE_BAD),
        regions=st.lists(REGIONS, max_size=3),
    )
    @example(goal=DEEP_GOAL, regions=[])
    def fuzz(goal: tuple[str, tuple | None], regions: list[str]) -> None:
        text, expected = goal
        request = JudgeTrial.Request(goal=text, regions=regions)
        reply = ask(
            node,
            tally,
            "sim_bridge referee/judge_trial (srv)",
            JudgeTrial,
            "referee/judge_trial",
            request,
        )
        if any(r != "pad:0.1,0.5,0.05,0.05" for r in regions):
            # a malformed region (or a well-formed one hypothesis wrote) is named, else judged
            assert reply.success or "region" in reply.message, (regions, reply.message)
        else:
            served_well = reply.success and bool(reply.reason)
            check_answer(text, served_well, not reply.success, reply.message, expected)

    fuzz()
    reply = call_service(node, JudgeTrial, "referee/judge_trial", JudgeTrial.Request())
    assert reply.success and not reply.trial_success, reply.message  # still serving


# -- the bridge's command topics ------------------------------------------------------------


@dataclass(frozen=True)
class Limits:
    """The bridge's own limits: the model's joint ranges and cell.yaml's velocity limit."""

    lower: np.ndarray  # (12,) left 6, right 6
    upper: np.ndarray
    step: np.ndarray  # (12,) the most a joint target may move in one control step
    tol: float

    ARMS = (slice(0, 6), slice(7, 13))
    GRIPPERS = (6, 13)

    def arms(self, command) -> np.ndarray:
        c = np.asarray(command, dtype=float)
        return np.concatenate([c[s] for s in self.ARMS])

    def within_range(self, command) -> bool:
        c = np.asarray(command, dtype=float)
        q = self.arms(c)
        g = c[list(self.GRIPPERS)]
        return bool(
            np.all(q >= self.lower - self.tol)
            and np.all(q <= self.upper + self.tol)
            and np.all(g >= -self.tol)
            and np.all(g <= 1 + self.tol)
        )

    def within_step(self, before, after) -> bool:
        return bool(np.all(np.abs(self.arms(after) - self.arms(before)) <= self.step + self.tol))


@pytest.fixture(scope="module")
def limits() -> Limits:
    from svip.cell.env import InsertionCell

    cell = InsertionCell()
    lower = np.concatenate([cell.arms[a].lower for a in ("left", "right")])
    upper = np.concatenate([cell.arms[a].upper for a in ("left", "right")])
    step = np.tile(cell.velocity_limits * cell.cfg.control_dt, 2)
    return Limits(lower, upper, step, cell.cfg.limit_tolerance)


@pytest.fixture(scope="module")
def commands(module_ros_node) -> Inbox:
    """Every /command the bridge publishes while the module runs (the last test checks them
    all against the joint ranges)."""
    return Inbox(module_ros_node, Float64MultiArray, "command", RELIABLE)


def settled_command(node, commands: Inbox) -> np.ndarray:
    """The bridge's applied command once the cell is at rest (lock-stepped and idle, it is
    published again every 0.2 s)."""
    wait_for(lambda: not status(node).busy_arms, 60, "the arms at rest")
    seen = len(commands.all())
    wait_for(lambda: len(commands.all()) > seen, 10, "the applied command")
    return np.array(commands.latest().data)


def action_cases(limits: Limits):
    """Actions built from the current command: small valid steps, and ones of the wrong
    length, non-finite, too fast, out of range, or with a gripper outside [0, 1]."""
    step = limits.step[0]

    def valid(deltas):
        def make(c):
            a = np.array(c)
            a[ARM_INDICES] += np.asarray(deltas) * step
            a[[6, 13]] = np.clip(a[[6, 13]], 0.0, 1.0)
            return a.tolist()

        return make

    def with_value(index, value):
        def make(c):
            a = list(c)
            a[index] = value
            return a

        return make

    def jump(index, factor):
        return lambda c: [v + (factor * step if k == index else 0.0) for k, v in enumerate(c)]

    arm_index = st.sampled_from(ARM_INDICES)
    return st.one_of(
        st.lists(st.floats(-0.8, 0.8), min_size=12, max_size=12).map(valid),
        st.sampled_from([0, 1, 7, 13, 15, 28, 1000, 100_000]).map(lambda n: lambda c: [0.0] * n),
        st.tuples(st.integers(0, 13), st.sampled_from([NAN, INF, -INF])).map(
            lambda t: with_value(*t)
        ),
        st.tuples(arm_index, st.sampled_from([1.5, 3.0, 50.0, -2.0, -50.0])).map(
            lambda t: jump(*t)
        ),
        st.tuples(arm_index, st.sampled_from([10.0, -10.0, 1e308, -1e308])).map(
            lambda t: with_value(*t)
        ),
        st.tuples(st.sampled_from([6, 13]), st.sampled_from([-0.5, 1.5, 1e300])).map(
            lambda t: with_value(*t)
        ),
    )


ARM_INDICES = [0, 1, 2, 3, 4, 5, 7, 8, 9, 10, 11, 12]


def action_verdict(limits: Limits, current: np.ndarray, data: list[float]) -> str | None:
    """What the bridge must name when it rejects `data` after `current` (the cell's rule:
    length, finite, then per arm, left first, its joint range, its velocity, its gripper);
    None: it must apply it."""
    if len(data) != 14:
        return "14 numbers"
    a = np.asarray(data)
    if not np.all(np.isfinite(a)):
        return "non-finite"
    for k, (arm, gripper) in enumerate(zip(Limits.ARMS, Limits.GRIPPERS, strict=True)):
        q, before = a[arm], current[arm]
        lower, upper, step = (
            x[6 * k : 6 * k + 6] for x in (limits.lower, limits.upper, limits.step)
        )
        if np.any((q < lower - limits.tol) | (q > upper + limits.tol)):
            return "outside"
        if np.any(np.abs(q - before) > step + limits.tol):
            return "velocity limit"
        if not -limits.tol <= a[gripper] <= 1 + limits.tol:
            return "gripper"
    return None


def test_action_topic(module_ros_node, graphs, tally, limits, commands) -> None:
    """Actions one at a time (lock-stepped: an accepted one is one control step): the bridge
    rejects exactly those beyond a limit, naming it, and every applied command is within the
    joint ranges and within the velocity limit of the one before."""
    node = module_ros_node
    reset(node, "id", 0)
    rejected = Inbox(node, String, "sim_bridge/rejected", RELIABLE)
    action = node.create_publisher(Float64MultiArray, "action", COMMAND)
    wait_for(lambda: action.get_subscription_count() > 0, 30, "the bridge's action subscription")
    current = settled_command(node, commands)
    first = len(commands.all())

    @FUZZ
    @given(case=action_cases(limits))
    def fuzz(case) -> None:
        nonlocal current
        data = [float(v) for v in case(current.tolist())]
        expected = action_verdict(limits, current, data)
        before, refusals = status(node).control_steps, len(rejected.all())

        def outcome():
            if len(rejected.all()) > refusals:
                return rejected.all()[-1].data
            return "stepped" if status(node).control_steps > before else None

        answer = served(
            tally,
            "sim_bridge action (topic)",
            "sim_bridge",
            lambda: (
                action.publish(Float64MultiArray(data=data))
                or wait_for(outcome, 20, "the bridge to reject or apply the action")
            ),
            lambda a: a != "stepped",
        )
        if expected is None:
            assert answer == "stepped", answer
            wait_for(lambda: list(commands.latest().data) == data, 5, "the applied action")
            current = np.array(data)
        else:
            assert "action rejected" in answer and expected in answer, (expected, answer)
        assert status(node).control_steps == before + (answer == "stepped")

    fuzz()
    # what reached the arms: each applied command within the velocity limit of the one before
    # (one control step per accepted action, published again unchanged while idle)
    applied = [np.array(m.data) for m in commands.all()[first:]]
    assert len(applied) > 1
    for a, b in itertools.pairwise(applied):
        assert limits.within_range(b) and limits.within_step(a, b), (a, b)
    # still serving: a valid action is applied
    before = status(node).control_steps
    action.publish(Float64MultiArray(data=current.tolist()))
    wait_for(lambda: status(node).control_steps == before + 1, 20, "one more control step")


def trajectory_msg(arm: str, times, positions, names=None) -> JointTrajectory:
    msg = JointTrajectory(joint_names=conv.arm_joint_names(arm)[:6] if names is None else names)
    for t, q in zip(times, positions, strict=True):
        sec = math.floor(t)
        nanosec = min(round((t - sec) * 1e9), 999_999_999)
        msg.points.append(
            JointTrajectoryPoint(
                positions=[float(v) for v in q],
                time_from_start=Duration(sec=int(sec), nanosec=int(nanosec)),
            )
        )
    return msg


def trajectory_cases(limits: Limits):
    """(message builder from (arm, its current 6 targets), what the rejection names; None:
    valid)."""
    mid = {
        "left": (limits.lower[:6] + limits.upper[:6]) / 2,
        "right": (limits.lower[6:] + limits.upper[6:]) / 2,
    }

    def inward(arm, q, index, amount):
        """q with joint `index` moved by `amount` towards the middle of its range."""
        moved = q.copy()
        moved[index] += amount if q[index] < mid[arm][index] else -amount
        return moved

    def slow(deltas, duration):
        def make(arm, q):  # from here to near the start pose, at most 1.5 rad/s
            goal = np.asarray(START) + np.asarray(deltas) * 0.2
            seconds = max(duration, float(np.max(np.abs(goal - q))) / 1.5)
            return trajectory_msg(arm, [0.0, seconds], [q, goal])

        return make

    def names(kind):
        def make(arm, q):
            other = "left" if arm == "right" else "right"
            listed = {
                "other arm": conv.arm_joint_names(other)[:6],
                "missing": conv.arm_joint_names(arm)[:5],
                "repeated": [conv.arm_joint_names(arm)[0]] * 6,
                "none": [],
                "many": [f"j{k}" for k in range(2000)],
            }[kind]
            return trajectory_msg(arm, [0.0, 1.0], [[0.0] * len(listed)] * 2, listed)

        return make

    def points(kind):
        def make(arm, q):
            if kind == "no points":
                return trajectory_msg(arm, [], [])
            if kind == "short":
                msg = trajectory_msg(arm, [0.0, 1.0], [q, q])
                msg.points[1].positions = list(q[:4])
                return msg
            if kind == "not increasing":
                return trajectory_msg(arm, [0.0, 1.0, 1.0], [q, q, q])
            if kind == "backwards":
                return trajectory_msg(arm, [0.0, 2.0, 1.0], [q, q, q])
            if kind == "negative time":
                msg = trajectory_msg(arm, [0.0, 1.0], [q, q])
                msg.points[0].time_from_start = Duration(sec=-5, nanosec=0)
                return msg
            if kind == "endless":
                return trajectory_msg(arm, [0.0, 2.0**31 - 1], [q, q])
            if kind == "days":
                return trajectory_msg(arm, [0.0, 1e5], [q, q])
            raise AssertionError(kind)

        return make

    def value(index, v):
        def make(arm, q):
            goal = q.copy()
            goal[index] = v
            return trajectory_msg(arm, [0.0, 10.0], [q, goal])

        return make

    def fast(index, amount):
        def make(arm, q):  # `amount` rad in 0.02 s: several times the velocity limit
            return trajectory_msg(arm, [0.0, 0.02], [q, inward(arm, q, index, amount)])

        return make

    def gripper(g):
        def make(arm, q):
            names = conv.arm_joint_names(arm)
            return trajectory_msg(arm, [0.0, 1.0], [[*q, 0.5], [*q, g]], names)

        return make

    def jump(index):
        def make(arm, q):  # starts 0.3 rad from the arm's command
            start = inward(arm, q, index, 0.3)
            return trajectory_msg(arm, [0.0, 5.0], [start, start])

        return make

    joint = st.integers(0, 5)
    return st.one_of(
        st.tuples(st.lists(st.floats(-1, 1), min_size=6, max_size=6), st.floats(0.2, 0.6)).map(
            lambda t: (slow(*t), None)
        ),
        st.sampled_from(["other arm", "missing", "repeated", "none", "many"]).map(
            lambda k: (names(k), ("joint_names",))
        ),
        st.sampled_from(
            [
                ("no points", "no points"),
                ("short", "positions"),
                ("not increasing", "strictly increase"),
                ("backwards", "strictly increase"),
                ("negative time", "start at >= 0"),
                ("endless", "longer than"),
                ("days", "longer than"),
            ]
        ).map(lambda k: (points(k[0]), (k[1],))),
        st.tuples(joint, st.sampled_from([NAN, INF, -INF])).map(
            lambda t: (value(*t), ("NaN or infinite",))
        ),
        st.tuples(joint, st.sampled_from([10.0, -10.0, 1e300])).map(
            lambda t: (value(*t), ("joint range",))
        ),
        st.tuples(joint, st.sampled_from([0.2, 0.5])).map(lambda t: (fast(*t), ("slow it down",))),
        st.sampled_from([-0.5, 1.5, NAN]).map(
            lambda g: (gripper(g), ("gripper" if math.isfinite(g) else "NaN",))
        ),
        joint.map(lambda j: (jump(j), ("slow it down",))),
    )


def test_trajectory_topics(module_ros_node, graphs, tally, limits, commands) -> None:
    """Trajectories for either arm: a bad one is rejected, naming what is wrong, and nothing
    moves (lock-stepped: no control step at all); a good one runs to its end within limits."""
    node = module_ros_node
    reset(node, "id", 0)
    rejected = Inbox(node, String, "sim_bridge/rejected", RELIABLE)
    pubs = {
        arm: node.create_publisher(JointTrajectory, f"{arm}/joint_trajectory", COMMAND)
        for arm in ("left", "right")
    }
    for arm, pub in pubs.items():
        wait_for(lambda p=pub: p.get_subscription_count() > 0, 30, f"the {arm} trajectory topic")
    blocks = {"left": slice(0, 6), "right": slice(7, 13)}

    current = settled_command(node, commands)

    @FUZZ
    @given(arm=st.sampled_from(["left", "right"]), case=trajectory_cases(limits))
    def fuzz(arm: str, case) -> None:
        nonlocal current
        make, expected = case
        msg = make(arm, current[blocks[arm]])
        before, refusals = status(node).control_steps, len(rejected.all())

        def outcome():
            if len(rejected.all()) > refusals:
                return rejected.all()[-1].data
            reply = status(node)
            return "ran" if reply.control_steps > before and not reply.busy_arms else None

        answer = served(
            tally,
            "sim_bridge {left,right}/joint_trajectory (topic)",
            "sim_bridge",
            lambda: pubs[arm].publish(msg) or wait_for(outcome, 60, "the trajectory's outcome"),
            lambda a: a != "ran",
        )
        if expected is None:
            assert answer == "ran", answer
            current = settled_command(node, commands)
            goal = np.array(msg.points[-1].positions)
            np.testing.assert_allclose(current[blocks[arm]], goal, atol=1e-6)
        else:
            assert f"{arm} trajectory rejected" in answer and says(answer, expected), answer
            assert status(node).control_steps == before  # nothing moved

    fuzz()
    # still serving: a slow move of the right arm runs
    q = settled_command(node, commands)[blocks["right"]]
    before = status(node).control_steps
    pubs["right"].publish(trajectory_msg("right", [0.0, 0.3], [q, q + 0.02]))
    wait_for(lambda: status(node).control_steps > before, 30, "the trajectory to run")


# -- perception's inputs --------------------------------------------------------------------


class LogWatch:
    """Lines of a node's log containing `marker`, counted: each bad message must add one."""

    def __init__(self, graphs: Graphs, node: str) -> None:
        self.graphs, self.node = graphs, node

    def lines(self, marker: str) -> list[str]:
        return [line for line in self.graphs.log(self.node).splitlines() if marker in line]

    def next_line(self, marker: str, before: int, timeout: float = 20.0) -> str | None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            found = self.lines(marker)
            if len(found) > before:
                return found[before]
            time.sleep(0.02)
        return None


def image_msg(encoding, height, width, data, stamp, frame, step=None) -> Image:
    itemsize = {"32FC1": 4, "16UC1": 2, "mono8": 1}.get(encoding, 1)
    return Image(
        header=Header(stamp=stamp, frame_id=frame),
        height=height,
        width=width,
        encoding=encoding,
        step=width * itemsize if step is None else step,
        data=bytes(data),
    )


def perception_cases():
    """(messages builder (stamp, camera frame), what the logged rejection names)."""
    depth, labels, info, pose = (
        "top/depth/image_raw",
        "top/segmentation/image_raw",
        "top/depth/camera_info",
        "top/camera_pose",
    )

    def bad_image(topic, encoding, h, w, n, step=None):
        return lambda s, f: [(topic, image_msg(encoding, h, w, b"\x01" * n, s, f, step))]

    def pair(d: Image, lab: Image):
        return lambda s, f: [
            (depth, _restamp(d, s, f)),
            (labels, _restamp(lab, s, f)),
        ]

    def float_depth(value, h=4, w=4):
        array = np.full((h, w), 0.5, np.float32)
        array[1, 2] = value
        return image_msg("32FC1", h, w, array.tobytes(), Time(), "")

    def mono8(h=4, w=4):
        return image_msg("mono8", h, w, np.ones((h, w), np.uint8).tobytes(), Time(), "")

    def wrong_frame(topic):
        def make(s, f):
            d = _restamp(float_depth(0.5), s, f)
            lab = _restamp(mono8(), s, f)
            (d if topic == depth else lab).header.frame_id = "elsewhere"
            return [(depth, d), (labels, lab)]

        return make

    def info_msg(k, w=640, h=480, frame=None):
        def make(s, f):
            return [
                (
                    info,
                    CameraInfo(
                        header=Header(stamp=s, frame_id=frame or f),
                        width=w,
                        height=h,
                        k=[float(v) for v in k],
                    ),
                )
            ]

        return make

    def pose_msg(position, q, frame="world"):
        def make(s, f):
            p = Pose(
                position=Point(x=position[0], y=position[1], z=position[2]),
                orientation=Quaternion(w=q[0], x=q[1], y=q[2], z=q[3]),
            )
            return [(pose, PoseStamped(header=Header(stamp=s, frame_id=frame), pose=p))]

        return make

    good_k = [600.0, 0, 319.5, 0, 600.0, 239.5, 0, 0, 1]
    return st.one_of(
        st.sampled_from(["rgb8", "bgr8", "", "32FC3", "16SC1", "8UC1", "64FC1"]).map(
            lambda e: (bad_image(depth, e, 2, 2, 12), ("depth: rejected", "encoding"))
        ),
        st.sampled_from(["rgb8", "32FC1", "bgr8", "", "16SC1"]).map(
            lambda e: (bad_image(labels, e, 2, 2, 16), ("labels: rejected", "encoding"))
        ),
        st.sampled_from(
            [
                (2, 2, 5, None, "do not fit"),
                (4, 4, 64, None, "do not fit"),
                (0, 0, 0, None, "empty image"),
                (0, 640, 0, None, "empty image"),
                (3, 3, 18, 7, "do not fit"),
                (2**31 - 1, 2**31 - 1, 8, None, "do not fit"),
            ]
        ).flatmap(
            lambda c: st.sampled_from(
                [
                    (bad_image(depth, "16UC1", c[0], c[1], c[2], c[3]), ("depth: rejected", c[4])),
                    (
                        bad_image(labels, "mono8", c[0], c[1], c[2] // 2, c[3]),
                        ("labels: rejected", c[4]),
                    ),
                ]
            )
        ),
        st.sampled_from([(4, 5), (5, 4), (1, 1), (40, 40)]).map(
            lambda hw: (pair(float_depth(0.5), mono8(*hw)), ("labels: rejected", "differ in size"))
        ),
        st.sampled_from([NAN, INF, -INF]).map(
            lambda v: (pair(float_depth(v), mono8()), ("labels: rejected", "NaN or infinite"))
        ),
        st.just((pair(float_depth(-1.0), mono8()), ("labels: rejected", "negative"))),
        st.just((pair(float_depth(0.5), mono8()), ("labels: rejected", "camera_info"))),
        st.sampled_from([depth, labels]).map(
            lambda t: (wrong_frame(t), ("labels: rejected", "frame"))
        ),
        st.sampled_from(
            [
                [NAN, 0, 319.5, 0, 600.0, 239.5, 0, 0, 1],
                [INF, 0, 319.5, 0, 600.0, 239.5, 0, 0, 1],
                [0.0] * 9,
                [-600.0, 0, 319.5, 0, 600.0, 239.5, 0, 0, 1],
                [600.0, 0, 319.5, 0, -1.0, 239.5, 0, 0, 1],
            ]
        ).map(lambda k: (info_msg(k), ("camera_info: rejected", "K"))),
        st.sampled_from([(0, 480), (640, 0), (0, 0)]).map(
            lambda wh: (info_msg(good_k, *wh), ("camera_info: rejected", "size"))
        ),
        st.sampled_from(
            [
                ((NAN, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0), "NaN"),
                ((0.0, INF, 1.0), (1.0, 0.0, 0.0, 0.0), "NaN"),
                ((0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0), "zero quaternion"),
                ((0.0, 0.0, 1.0), (NAN, 0.0, 0.0, 0.0), "NaN"),
            ]
        ).map(lambda c: (pose_msg(c[0], c[1]), ("camera_pose: rejected", c[2]))),
        st.sampled_from(["", "map", "top_camera_optical_frame"]).map(
            lambda fr: (pose_msg((0, 0, 1), (1, 0, 0, 0), fr), ("camera_pose: rejected", "frame"))
        ),
    )


def _restamp(msg, stamp: Time, frame: str):
    msg.header = Header(stamp=stamp, frame_id=frame)
    return msg


def publishers(node, topics: dict[str, tuple[type, object]]) -> dict:
    """A publisher per topic, each matched with its subscribers in the graph."""
    pubs = {t: node.create_publisher(kind, t, qos) for t, (kind, qos) in topics.items()}
    for topic, pub in pubs.items():
        wait_for(lambda p=pub: p.get_subscription_count() > 0, 30, f"a subscriber of {topic}")
    return pubs


def fuzz_topics(node, graphs, tally, interface: str, name: str, topics: dict, cases, frame=""):
    """Publish each case's messages (stamped far ahead of the cell's time, never paired with
    its frames) to node `name`'s topics; a bad one must be dropped with a logged reason: one
    more log line with its marker, naming what is wrong."""
    pubs = publishers(node, topics)
    log = LogWatch(graphs, name)
    sent = iter(range(1_000_000))

    @FUZZ
    @given(case=cases)
    def fuzz(case) -> None:
        make, expect = case
        messages = make(Time(sec=HUGE_STAMP + next(sent), nanosec=0), frame)

        def send() -> None:
            for topic, msg in messages:
                pubs[topic].publish(msg)

        if expect is None:  # good: served, nothing to log
            send()
            return
        marker, expected = expect
        before = len(log.lines(marker))

        def ask():
            send()
            line = log.next_line(marker, before, 3.0)
            if line is None:  # a best-effort message lost (or a pair broken by the cell's own)
                send()
                line = log.next_line(marker, before, 10.0)
            return line

        line = served(tally, interface, name, ask, bool)
        assert line is not None, f"no logged reason for {marker} ({expected})"
        assert expected in line, line

    fuzz()


def test_perception_topics(module_ros_node, graphs, tally) -> None:
    """Malformed images, camera infos and poses (and mismatched pairs of depth and labels):
    each dropped with a logged reason naming what is wrong; perception keeps publishing."""
    node = module_ros_node
    objects = Inbox(node, DetectedObjects, "perception/objects", RELIABLE)
    infos = Inbox(node, CameraInfo, "top/depth/camera_info", SENSOR)
    reset(node, "id", 0)
    camera_frame = wait_for(infos.latest, 30, "the camera info").header.frame_id
    wait_for(objects.latest, 60, "perception's objects")
    topics = {
        "top/depth/image_raw": (Image, SENSOR),
        "top/segmentation/image_raw": (Image, SENSOR),
        "top/depth/camera_info": (CameraInfo, SENSOR),
        "top/camera_pose": (PoseStamped, RELIABLE),
    }
    interface = "perception image/info/pose inputs (topics)"
    fuzz_topics(
        node, graphs, tally, interface, "perception", topics, perception_cases(), camera_frame
    )
    reset(node, "id", 0)  # a fresh frame: still perceived
    objects.clear()
    wait_for(objects.latest, 60, "perception's objects after the barrage")
    assert "internal error" not in graphs.log("perception")


# -- the monitor's inputs ---------------------------------------------------------------------


def monitor_cases():
    """(messages builder (stamp, frame), what the monitor's logged rejection names)."""
    names = conv.JOINT_NAMES

    def joints(nm, positions):
        def make(s, _frame):
            msg = JointState(header=Header(stamp=s), name=list(nm), position=list(positions))
            return [("joint_states", msg)]

        return make

    def objects(items, frame="world"):
        def make(s, _frame):
            hdr = Header(stamp=s, frame_id=frame)
            msg = DetectedObjects(header=hdr)
            for name, pos, half, yaw in items:
                msg.objects.append(
                    DetectedObject(
                        header=hdr,
                        name=name,
                        position=Point(x=pos[0], y=pos[1], z=pos[2]),
                        half_extents=_vector(half),
                        yaw=yaw,
                        num_points=10,
                    )
                )
            return [("perception/objects", msg)]

        return make

    def cloud(kind):
        def make(s, _frame):
            msg = conv.cloud(np.zeros((4, 3)), np.full(4, 5), Header(stamp=s, frame_id="world"))
            msg.fields = list(msg.fields)
            if kind == "no x":
                msg.fields = [f for f in msg.fields if f.name != "x"]
            elif kind == "x float64":
                msg.fields[0] = PointField(name="x", offset=0, datatype=PointField.FLOAT64, count=1)
            elif kind == "short data":
                msg.data = bytes(msg.data)[:-3]
            elif kind == "step 0":
                msg.point_step = 0
            elif kind == "big-endian":
                msg.is_bigendian = True
            elif kind == "no label":
                msg.fields = msg.fields[:3]
            elif kind == "label float":
                msg.fields[3] = PointField(
                    name="label", offset=12, datatype=PointField.FLOAT32, count=1
                )
            elif kind == "outside":
                msg.fields[3] = PointField(
                    name="label", offset=14, datatype=PointField.UINT32, count=1
                )
            elif kind == "huge width":
                msg.width = 2**32 - 1
            elif kind == "frame":  # the camera's optical frame is known (test_graph_frames)
                msg.header.frame_id = "elsewhere"
            return [("perception/points", msg)]

        return make

    q = [0.0] * 14
    peg = ((0.1, 0.5, 0.02), (0.05, 0.01, 0.01), 0.0)
    return st.one_of(
        st.sampled_from([0, 1, 13, 15, 1000]).map(
            lambda n: (joints(names, [0.0] * n), ("joint_states: rejected", "names but"))
        ),
        st.sampled_from(
            [names[:13], names[1:], ["a"] * 14, [], [f"j{k}" for k in range(20000)]]
        ).map(lambda nm: (joints(nm, [0.0] * len(nm)), ("joint_states: rejected", "missing"))),
        st.tuples(st.integers(0, 13), st.sampled_from([NAN, INF, -INF])).map(
            lambda t: (
                joints(names, [t[1] if k == t[0] else 0.0 for k in range(14)]),
                ("joint_states: rejected", "NaN or infinite"),
            )
        ),
        st.sampled_from(
            [
                ([("", *peg)], "without a name"),
                ([("peg", *peg), ("peg", *peg)], "listed twice"),
                ([("peg", (NAN, 0.5, 0.02), *peg[1:])], "NaN"),
                ([("peg", (INF, 0.5, 0.02), *peg[1:])], "NaN or infinite"),
                ([("peg", peg[0], (INF, 0.01, 0.01), 0.0)], "infinite"),
                ([("peg", peg[0], (-0.05, 0.01, 0.01), 0.0)], "negative half extents"),
                ([("peg", peg[0], peg[1], INF)], "infinite yaw"),
                ([(f"o{k}", *peg) for k in range(3000)] + [("o0", *peg)], "listed twice"),
            ]
        ).map(lambda c: (objects(c[0]), ("objects: rejected", c[1]))),
        st.sampled_from(["", "map", "top_camera_optical_frame"]).map(
            lambda fr: (objects([("peg", *peg)], fr), ("objects: rejected", "frame"))
        ),
        st.sampled_from(
            [
                ("no x", "float32 field 'x'"),
                ("x float64", "float32 field 'x'"),
                ("short data", "bytes"),
                ("step 0", "bytes"),
                ("big-endian", "big-endian"),
                ("no label", "'label'"),
                ("label float", "unsigned integer"),
                ("outside", "outside the point"),
                ("huge width", "bytes"),
                ("frame", "frame"),
            ]
        ).map(lambda c: (cloud(c[0]), ("points: rejected", c[1]))),
        st.just((joints(names, q), None)),  # valid: served, nothing to log
    )


def _vector(values):
    from geometry_msgs.msg import Vector3

    return Vector3(x=float(values[0]), y=float(values[1]), z=float(values[2]))


def monitor_probe():  # a goal the monitor ends at once
    return WaitForSubgoal.Goal(condition="(HandEmpty left)", timeout_s=0.0)


def monitor_client(node):
    return answered_action_client(node, WaitForSubgoal, "wait_for_subgoal", monitor_probe())


def test_monitor_topics(module_ros_node, graphs, tally) -> None:
    """Malformed joint states, detected objects and clouds: each dropped by the scene graph
    monitor with a logged reason naming what is wrong; it keeps building its graph."""
    node = module_ros_node
    reset(node, "id", 0)
    topics = {
        "joint_states": (JointState, RELIABLE),
        "perception/objects": (DetectedObjects, RELIABLE),
        "perception/points": (PointCloud2, SENSOR),
    }
    interface = "scene_graph_monitor inputs (topics)"
    fuzz_topics(node, graphs, tally, interface, "scene_graph_monitor", topics, monitor_cases())
    reset(node, "id", 0)  # the bridge's state again: the graph is built from it
    client = monitor_client(node)
    accepted, result = action_result(
        client, WaitForSubgoal.Goal(condition="(HandEmpty left)", timeout_s=20.0)
    )
    assert accepted and result.success, result.message
    for name in ("scene_graph_monitor", "perception", "planner", "policy_runner"):
        assert "internal error" not in graphs.log(name), name


# -- the monitor's action -------------------------------------------------------------------

MONITOR_VALID = ["(HandEmpty left)", "(AtGrasp right peg)", "(AtPose socket)", "(DoneBiOp insert)"]
MONITOR_BAD = [*COMMON_BAD, ("", ("empty",))]


def test_wait_for_subgoal(module_ros_node, graphs, tally) -> None:
    node = module_ros_node
    reset(node, "id", 0)
    client = monitor_client(node)

    @FUZZ
    @given(
        condition=goal_cases(MONITOR_VALID, lambda o: f"(AtGrasp right {o})", MONITOR_BAD),
        any_change=st.booleans(),
        timeout=st.one_of(st.sampled_from([0.0, 0.05, 0.2]), ODD),
    )
    def fuzz(condition, any_change: bool, timeout: float) -> None:
        text, expected = condition
        goal = WaitForSubgoal.Goal(condition=text, any_change=any_change, timeout_s=timeout)
        if not math.isfinite(timeout) or timeout < 0:
            expected = ("timeout_s",)
        elif timeout > 1.0:
            return  # a long wait that may well hold: the cancel test below has those
        elif any_change and text.strip():
            expected = ("not both",)
        elif any_change:
            expected = None
        accepted, result = served(
            tally,
            "scene_graph_monitor wait_for_subgoal (action)",
            "scene_graph_monitor",
            lambda: action_result(client, goal),
            lambda r: r[1] is None or (not r[1].success and not r[1].timed_out),
        )
        assert accepted
        refused = not result.success and not result.timed_out
        if refused and expected:
            assert result.message.startswith("bad request"), result.message
        check_answer(text, not refused, refused, result.message, expected)

    fuzz()
    cancel_mid_way_and_crowd(node, client, tally)
    accepted, result = action_result(
        client, WaitForSubgoal.Goal(condition="(HandEmpty left)", timeout_s=5.0)
    )
    assert accepted and result.success, result.message  # still serving


def cancel_mid_way_and_crowd(node, client, tally) -> None:
    """A wait cancelled mid-way ends "canceled"; more waiting goals than the monitor watches
    (max_goals 6) are refused; the others still end at their deadline."""
    interface = "scene_graph_monitor wait_for_subgoal (action)"
    tally.request(interface, "scene_graph_monitor")
    never = WaitForSubgoal.Goal(condition="(AtGrasp left peg)", timeout_s=60.0)
    sent = client.send_goal_async(never)
    handle = wait_for(lambda: sent.result() if sent.done() else None, 30, "goal response")
    assert handle.accepted  # accepted: it runs until its condition, deadline or a cancel
    result = handle.get_result_async()
    handle.cancel_goal_async()
    wait_for(result.done, 30, "the cancelled wait's result")
    tally.answer(interface, True)
    assert result.result().result.message == "canceled", result.result().result.message
    clients = [client] + [
        LockedActionClient(node, WaitForSubgoal, "wait_for_subgoal") for _ in range(7)
    ]
    for c in clients[1:]:  # each fresh client receives answers
        prove_answers(node, c, "wait_for_subgoal", monitor_probe())
    goals = [WaitForSubgoal.Goal(condition="(AtGrasp left peg)", timeout_s=3.0)] * len(clients)
    futures = [c.send_goal_async(g) for c, g in zip(clients, goals, strict=True)]
    for _ in futures:
        tally.request(interface, "scene_graph_monitor")
    handles = [
        wait_for(lambda f=f: f.result() if f.done() else None, 30, "a goal response")
        for f in futures
    ]
    accepted = [h for h in handles if h.accepted]
    assert 1 <= len(handles) - len(accepted) <= 2, "more goals than max_goals were accepted"
    for h in handles:
        if not h.accepted:
            tally.answer(interface, True)
    for h in accepted:
        future = h.get_result_async()
        wait_for(future.done, 30, "a crowded wait's result")
        tally.answer(interface, False)
        assert future.result().result.timed_out, future.result().result.message


# -- the planner ------------------------------------------------------------------------------

PLAN_VALID = ["(DoneBiOp insert)", "(HandEmpty left)", "(On peg table)"]
PLAN_BAD = [
    *COMMON_BAD,
    ("(and)", ("empty conjunction",)),
    ("(On ?x table)", ("variables",)),
    ("(DoneBiOp insert peg)", ("argument",)),
    ("(On table peg)", ("'table' is a",)),
]
PLAN_TIMEOUTS = st.one_of(st.sampled_from([0.5, 1.0, 2.0]), ODD, st.just(601.0))
MAX_PLAN_TIMEOUT_S = 600.0  # config/nodes/planner.yaml max_plan_timeout_s


def plan_expectation(goal: tuple[str, tuple | None], timeout: float, seed: int):
    """What plan_task must name first: the timeout, the goal, then the seed."""
    if not 0 < timeout <= MAX_PLAN_TIMEOUT_S:
        return ("timeout",)
    if goal[1] is None and not 0 <= seed <= MAX_SEED:
        return ("seed",)
    return goal[1]


def test_plan_task(module_ros_node, graphs, tally) -> None:
    """Goals, timeouts and seeds, in the start scene of setup id."""
    node = module_ros_node
    goals = goal_cases(PLAN_VALID, lambda o: f"(On peg {o})", PLAN_BAD)
    reset(node, "id", 0)

    @FUZZ
    @given(
        goal=goals,
        timeout=PLAN_TIMEOUTS,
        seed=st.one_of(st.integers(0, 20), INT64),
    )
    @example(goal=DEEP_GOAL, timeout=1.0, seed=0)
    @example(goal=("(DoneBiOp insert)", None), timeout=1e308, seed=0)
    @example(goal=("(DoneBiOp insert)", None), timeout=1.0, seed=-1)
    @example(goal=("(DoneBiOp insert)", None), timeout=1.0, seed=2**62)
    def fuzz(goal, timeout: float, seed: int) -> None:
        request = PlanTask.Request(goal=goal[0], timeout=timeout, seed=seed)
        expected = plan_expectation(goal, timeout, seed)
        reply = ask(node, tally, "planner plan_task (srv)", PlanTask, "plan_task", request, 120)
        planned = reply.success or reply.message.startswith("no plan")  # or why there is none
        check_answer(goal[0], planned, not reply.success, reply.message, expected)
        if not reply.success:
            assert not reply.plan.steps

    fuzz()
    reply = call_service(node, PlanTask, "plan_task", PlanTask.Request(goal="(DoneBiOp insert)"))
    assert reply.success and reply.plan.steps, reply.message  # still serving


def planner_probe():  # a goal the planner refuses at once
    return ExecutePlan.Goal(goal="(Levitate peg)")


def planner_client(node):
    return answered_action_client(node, ExecutePlan, "execute_plan", planner_probe(), timeout=120)


def stale_plan(kind: str) -> Plan:
    plan = Plan(goal="(DoneBiOp insert)")
    plan.header.stamp = Time(sec=12345 if kind != "zero" else 0, nanosec=0)
    step = {
        "skill": PlanStep(kind=PlanStep.LEARNED_SKILL, action="insert"),
        "unknown": PlanStep(kind=7, action="juggle", arguments=["x"] * 100),
        "trajectory": PlanStep(
            kind=PlanStep.MOTION_PRIMITIVE,
            action="transit",
            trajectories=[trajectory_msg("right", [0.0, 1.0], [[NAN] * 6, [0.0] * 6])],
        ),
        "zero": PlanStep(action="insert"),
    }[kind]
    plan.steps = [step] * (1000 if kind == "unknown" else 1)
    return plan


def test_execute_plan(module_ros_node, graphs, tally) -> None:
    """Bad goals and plans are aborted with a message; a goal cancelled mid-way ends canceled;
    of two goals at once one runs and the other is answered busy; then plan_task still works."""
    node = module_ros_node
    reset(node, "id", 0)
    client = planner_client(node)
    interface = "planner execute_plan (action)"

    @FUZZ
    @given(
        goal=goal_cases(["(Levitate peg)"], lambda o: f"(On peg {o})", PLAN_BAD),
        plan=st.sampled_from([None, "skill", "unknown", "trajectory", "zero"]),
        max_replans=st.sampled_from([0, 1, 2**32 - 1]),
        seed=st.one_of(st.integers(0, 20), INT64),
    )
    def fuzz(goal, plan, max_replans: int, seed: int) -> None:
        text, expected = goal
        if expected is None and "Levitate" in text:
            expected = ("Levitate",)  # the "valid" atom given is an unknown predicate
        if plan is not None:
            expected = ("not made by this planner",)
        if expected is None or (expected == () and not text.strip()):
            return  # a good goal (or the default one) would run the whole insertion
        request = ExecutePlan.Goal(
            goal=text,
            max_replans=max_replans,
            seed=seed,
            plan=stale_plan(plan) if plan else Plan(),
        )
        accepted, result = served(
            tally,
            interface,
            "planner",
            lambda: action_result(client, request, 120),
            lambda r: r[1] is None or not r[1].success,
        )
        assert accepted
        assert not result.success and says(result.message, expected), (text[:80], result.message)

    fuzz()
    for seed in (-1, MAX_SEED + 1):  # a goal that holds already, planned with a bad seed
        request = ExecutePlan.Goal(goal="(HandEmpty left)", seed=seed)
        accepted, result = served(
            tally,
            interface,
            "planner",
            lambda r=request: action_result(client, r, 120),
            lambda r: r[1] is None or not r[1].success,
        )
        assert accepted and not result.success and "seed" in result.message, result.message
    cancel_and_two_clients(node, client, tally)
    reset(node, "id", 0)  # the cancelled run left the left arm where its first step ended
    request = PlanTask.Request(goal="(DoneBiOp insert)", timeout=20.0)
    reply = call_service(node, PlanTask, "plan_task", request, timeout=60)
    assert reply.success, reply.message  # still serving


def cancel_and_two_clients(node, client, tally) -> None:
    interface = "planner execute_plan (action)"
    reset(node, "id", 0)
    second = LockedActionClient(node, ExecutePlan, "execute_plan")
    prove_answers(node, second, "execute_plan", planner_probe(), timeout=120)
    goal = ExecutePlan.Goal(goal="(DoneBiOp insert)", seed=0)
    feedback: list = []
    tally.request(interface, "planner")
    sent = client.send_goal_async(goal, feedback_callback=lambda f: feedback.append(f.feedback))
    handle = wait_for(lambda: sent.result() if sent.done() else None, 60, "goal response")
    assert handle.accepted
    wait_for(lambda: any(f.status == "executing" for f in feedback), 60, "the first step")
    # a second client meanwhile: answered busy, and plan_task too
    tally.request(interface, "planner")
    accepted, busy = action_result(second, ExecutePlan.Goal(goal="(DoneBiOp insert)"), 60)
    tally.answer(interface, True)
    assert accepted and not busy.success and "busy" in busy.message, busy.message
    reply = ask(
        node,
        tally,
        "planner plan_task (srv)",
        PlanTask,
        "plan_task",
        PlanTask.Request(goal="(On peg table)"),
    )
    assert not reply.success and "busy" in reply.message, reply.message
    # cancelled mid-way (the first step running)
    result = handle.get_result_async()
    handle.cancel_goal_async()
    wait_for(result.done, 90, "the cancelled execution's result")
    tally.answer(interface, True)
    answer = result.result().result
    assert not answer.success and "cancel" in answer.message, answer.message
    wait_for(lambda: not status(node).busy_arms, 60, "the arms at rest")


# -- the policy runner ------------------------------------------------------------------------


def runner_probe():  # a goal the runner refuses at once
    return RunSkill.Goal(skill="no_such_skill", timeout_s=0.5)


def runner_client(node):
    return answered_action_client(node, RunSkill, "run_skill", runner_probe())


def test_run_skill(module_ros_node, graphs, tally) -> None:
    """Bad goals are aborted with a message, good short ones run to their deadline; a run
    cancelled mid-way ends canceled; of two goals at once the second is refused."""
    node, interface = module_ros_node, "policy_runner run_skill (action)"
    client = runner_client(node)
    reset(node, "id", 0)

    @FUZZ
    @given(
        skill=st.one_of(st.just("insert"), st.sampled_from(["", "Insert", "handoff"]), TEXT),
        timeout=st.one_of(st.sampled_from([0.05, 0.2]), ODD, st.just(121.0)),
        seed=st.one_of(st.integers(0, 20), INT64),
    )
    @example(skill="insert", timeout=0.2, seed=-1)
    def fuzz(skill: str, timeout: float, seed: int) -> None:
        expected = None
        if skill != "insert":
            expected = ("unknown skill",)
        elif not 0 <= timeout <= 120:
            expected = ("timeout_s",)
        elif not 0 <= seed <= MAX_SEED:
            expected = ("seed",)
        goal = RunSkill.Goal(skill=skill, timeout_s=timeout, seed=seed)
        accepted, result = served(
            tally,
            interface,
            "policy_runner",
            lambda: action_result(client, goal, 60),
            lambda r: r[1] is None or r[1].reason == "error",
        )
        assert accepted
        if expected is None:
            assert result.reason in ("deadline", "subgoal"), result.message
        else:
            assert result.reason == "error" and says(result.message, expected), result.message

    fuzz()
    wait_for(lambda: not status(node).busy_arms, 60, "the arms at rest")
    reset(node, "id", 0)
    # cancelled mid-way
    feedback: list = []
    tally.request(interface, "policy_runner")
    sent = client.send_goal_async(
        RunSkill.Goal(skill="insert", timeout_s=30.0),
        feedback_callback=lambda f: feedback.append(f.feedback),
    )
    handle = wait_for(lambda: sent.result() if sent.done() else None, 30, "goal response")
    assert handle.accepted
    wait_for(lambda: feedback, 30, "the run's feedback")
    # a second client meanwhile: refused (one run at a time)
    second = LockedActionClient(node, RunSkill, "run_skill")
    prove_answers(node, second, "run_skill", runner_probe())
    tally.request(interface, "policy_runner")
    refused, _ = action_result(second, RunSkill.Goal(skill="insert", timeout_s=1.0), 30)
    tally.answer(interface, True)
    assert not refused, "a second run was accepted while one ran"
    result = handle.get_result_async()
    handle.cancel_goal_async()
    wait_for(result.done, 30, "the cancelled run's result")
    tally.answer(interface, True)
    assert result.result().result.reason == "canceled", result.result().result.message
    # still serving
    accepted, result = action_result(client, RunSkill.Goal(skill="insert", timeout_s=0.2), 30)
    assert accepted and result.reason in ("deadline", "subgoal"), result.message


# -- the switching-condition and feasibility services ----------------------------------------


def box_cloud(centre, n: int = 200, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.asarray(centre) + rng.uniform(-1, 1, (n, 3)) * [0.06, 0.01, 0.01]


SCENE = {"peg": box_cloud([0.15, 0.5, 0.05]), "socket": box_cloud([-0.15, 0.5, 0.05], seed=1)}


def cloud_cases():
    """(object names, clouds, what the refusal names; None: valid)."""
    world = Header(frame_id="world")

    def clouds(points: dict, frame="world"):
        return [conv.cloud(c, None, Header(frame_id=frame)) for c in points.values()]

    def broken(kind):
        msg = conv.cloud(SCENE["peg"], None, world)
        if kind == "short":
            msg.data = bytes(msg.data)[:-1]
        elif kind == "no z":
            msg.fields = [f for f in msg.fields if f.name != "z"]
        elif kind == "big-endian":
            msg.is_bigendian = True
        return msg

    names = st.sampled_from([["peg", "socket"], ["peg"], ["socket"], ["socket", "peg"]])
    return st.one_of(
        names.map(lambda n: (n, clouds({k: SCENE[k] for k in n}), None)),
        st.just((["peg", "socket"], clouds(SCENE)[:1], "object names but")),
        st.just(([], [], "no objects")),
        st.just((["peg", "peg"], clouds(SCENE), "twice")),
        st.just((["", "socket"], clouds(SCENE), "without a name")),
        FRESH.map(lambda o: ([o], clouds({o: SCENE["peg"]}), "unknown objects")),
        st.sampled_from([0, 1, 5]).map(
            lambda n: (["peg"], clouds({"peg": SCENE["peg"][:n]}), "points")
        ),
        st.sampled_from([NAN, INF, -INF]).map(
            lambda v: (
                ["peg"],
                clouds({"peg": np.where(np.eye(200, 3) > 0, v, SCENE["peg"])}),
                "NaN or infinite",
            )
        ),
        st.sampled_from([1e6, 3e38]).map(
            lambda v: (["peg"], clouds({"peg": SCENE["peg"] * v}), "non-finite samples")
        ),
        st.sampled_from(["short", "no z", "big-endian"]).map(
            lambda k: (["peg"], [broken(k)], "cloud of 'peg'")
        ),
        # unknown frames (the camera's optical frame is known: its clouds are brought into the
        # world by /top/camera_pose, svip_ros.frames)
        st.sampled_from(["", "map", "top_camera"]).map(
            lambda fr: (["peg"], clouds({"peg": SCENE["peg"]}, fr), "frame")
        ),
        st.just((["peg"], [conv.cloud(box_cloud([0.1, 0.5, 0.0], 200_000), None, world)], None)),
    )


FAR_CLOUD = (
    ["peg"],
    [conv.cloud(SCENE["peg"] * 1e6, None, Header(frame_id="world"))],
    "non-finite samples",
)
CAMERA_CLOUD = (["peg"], [conv.cloud(SCENE["peg"], None, Header(frame_id="top"))], "frame")


def test_get_switching_condition(module_ros_node, graphs, tally) -> None:
    node = module_ros_node

    @FUZZ
    @given(
        skill=st.one_of(st.just("insert"), st.sampled_from(["", "handoff", "INSERT"]), TEXT),
        objects=cloud_cases(),
        n=st.one_of(st.integers(1, 4), st.sampled_from([0, 65, 2**32 - 1])),
        seed=INT64,
        variables=st.one_of(st.just(0), st.integers(3, 255)),  # 0: SAMPLE_ALL; 3..: unknown
    )
    @example(skill="insert", objects=FAR_CLOUD, n=2, seed=0, variables=0)
    @example(skill="insert", objects=CAMERA_CLOUD, n=2, seed=0, variables=0)
    def fuzz(skill: str, objects, n: int, seed: int, variables: int) -> None:
        names, clouds, expected = objects
        if skill != "insert":
            expected = "unknown skill"
        elif not 1 <= n <= 64:
            expected = "num_samples"
        elif variables:
            expected = "variables must be one of"
        request = GetSwitchingCondition.Request(
            skill=skill, object_names=names, object_clouds=clouds, num_samples=n, seed=seed
        )
        request.variables = variables
        reply = ask(
            node,
            tally,
            "switching_conditions get_switching_condition (srv)",
            GetSwitchingCondition,
            "get_switching_condition",
            request,
            120,
        )
        if expected is None:
            assert reply.success and len(reply.samples) == n, reply.message
            for sample in reply.samples:
                conv.from_switching_condition(sample)  # finite, well formed
        else:
            assert not reply.success and expected in reply.message, (expected, reply.message)
            assert not reply.samples

    fuzz()
    request = GetSwitchingCondition.Request(
        skill="insert",
        object_names=list(SCENE),
        object_clouds=[conv.cloud(c, None, Header(frame_id="world")) for c in SCENE.values()],
        num_samples=2,
        seed=1,
    )
    reply = call_service(node, GetSwitchingCondition, "get_switching_condition", request, 120)
    assert reply.success and len(reply.samples) == 2, reply.message  # still serving


def configuration_cases():
    """(start configurations, what the refusal names; None: valid)."""

    def states(n, change=None):
        rows = []
        for k in range(n):
            msg = conv.cell_joint_state(0.0, [*START, 1.0, *START, 1.0])
            if change is not None and k == n - 1:
                change(msg)
            rows.append(msg)
        return rows

    def setter(index, value):
        def change(msg):
            positions = list(msg.position)
            positions[index] = value
            msg.position = positions

        return change

    return st.one_of(
        st.integers(1, 5).map(lambda n: (states(n), None)),
        st.just(([], "no start configurations")),
        st.tuples(st.integers(0, 12), st.sampled_from([NAN, INF, -INF])).map(
            lambda t: (states(2, setter(*t)), "NaN" if t[0] not in (6, 13) else None)
        ),
        st.just((states(1, lambda m: _keep(m, 10)), "missing joints")),
        st.just((states(1, lambda m: setattr(m, "position", m.position[:3])), "names but")),
        st.just((states(1, lambda m: setattr(m, "name", [])), "names but")),
    )


def _keep(msg: JointState, n: int) -> None:
    msg.name, msg.position = msg.name[:n], msg.position[:n]


def obstacle_cases():
    from svip_msgs.msg import Obstacle

    def obstacle(position=(0.0, 0.5, 0.05), feature=(1, 0, 0.02, 0.02, 0.1), name="o"):
        return Obstacle(
            name=name,
            position=Point(x=position[0], y=position[1], z=position[2]),
            shape_feature=[float(v) for v in feature],
        )

    return st.one_of(
        st.integers(0, 3).map(lambda n: ([obstacle(name=f"o{k}") for k in range(n)], None)),
        st.sampled_from([0, 3, 6, 1000]).map(
            lambda n: ([obstacle(feature=[0.1] * n)], "shape_feature")
        ),
        st.sampled_from([NAN, INF]).map(lambda v: ([obstacle(position=(v, 0, 0))], "NaN")),
        st.sampled_from([NAN, -INF]).map(
            lambda v: ([obstacle(feature=(1, 0, v, 0.02, 0.1))], "NaN")
        ),
    )


def test_check_feasibility(module_ros_node, graphs, tally) -> None:
    node = module_ros_node
    interface = "feasibility check_feasibility (srv)"
    check = functools.partial(ask, node, tally, interface, CheckFeasibility, "check_feasibility")

    @FUZZ
    @given(
        skill=st.one_of(st.just("insert"), st.sampled_from(["", "handoff"]), TEXT),
        configurations=configuration_cases(),
        obstacles=obstacle_cases(),
        margin=st.one_of(st.sampled_from([0.0, 0.01, 0.5, 1e308]), ODD),
    )
    def fuzz(skill: str, configurations, obstacles, margin: float) -> None:
        starts, expected = configurations
        if skill != "insert":
            expected = "unknown skill"
        elif not (math.isfinite(margin) and margin >= 0):
            expected = "margin"
        elif expected is None:
            expected = obstacles[1]
        request = CheckFeasibility.Request(
            skill=skill, start_configurations=starts, obstacles=obstacles[0], margin=margin
        )
        reply = check(request)
        if expected is None:
            assert reply.success and len(reply.safe) == len(starts), reply.message
            assert len(reply.predicted_distance) == len(starts) * len(obstacles[0])
        else:
            assert not reply.success and expected in reply.message, (expected, reply.message)

    fuzz()
    # a batch above max_queries (configurations x obstacles) is refused
    many = CheckFeasibility.Request(
        skill="insert",
        start_configurations=[conv.cell_joint_state(0.0, [*START, 1.0, *START, 1.0])] * 400,
        obstacles=[
            conv.obstacle(f"o{k}", [0.0, 0.5, 0.05], [1, 0, 0.02, 0.02, 0.1]) for k in range(300)
        ],
    )
    reply = check(many)
    assert not reply.success and "max_queries" in reply.message, reply.message
    good = CheckFeasibility.Request(
        skill="insert",
        start_configurations=[conv.cell_joint_state(0.0, [*START, 1.0, *START, 1.0])],
        obstacles=[conv.obstacle("o", [0.0, 0.5, 0.05], [1, 0, 0.02, 0.02, 0.1])],
    )
    reply = call_service(node, CheckFeasibility, "check_feasibility", good)
    assert reply.success and len(reply.safe) == 1, reply.message  # still serving


def test_two_clients_at_once(module_ros_node, graphs, tally) -> None:
    """Two clients (two nodes) calling the services at the same time, good requests and bad:
    each call answered as it would be alone (plan_task may say it is busy with the other's)."""
    good_clouds = [conv.cloud(c, None, Header(frame_id="world")) for c in SCENE.values()]
    calls = (
        (GetCellStatus, "get_cell_status", GetCellStatus.Request(), (True,)),
        (ResetCell, "reset_cell", ResetCell.Request(setup="moon"), (False,)),
        (JudgeTrial, "referee/judge_trial", JudgeTrial.Request(goal="(On"), (False,)),
        (CheckFeasibility, "check_feasibility", CheckFeasibility.Request(skill="insert"), (False,)),
        (
            GetSwitchingCondition,
            "get_switching_condition",
            GetSwitchingCondition.Request(
                skill="insert", object_names=list(SCENE), object_clouds=good_clouds, num_samples=1
            ),
            (True,),
        ),
        (
            PlanTask,
            "plan_task",
            PlanTask.Request(goal="(HandEmpty left)", timeout=5.0),
            (True, False),
        ),
    )
    errors: list[BaseException] = []

    def call_all(client) -> None:
        try:
            for _ in range(4):
                for srv, name, request, ok in calls:
                    reply = served(
                        tally, "two clients at once (6 services)", "*",
                        lambda s=srv, n=name, r=request: call_service(client, s, n, r, 60),
                        lambda r: not r.success,
                    )  # fmt: skip
                    assert reply.success in ok and reply.message, (name, reply.message)
                    if name == "plan_task" and not reply.success:
                        assert "busy" in reply.message, reply.message
        except BaseException as exc:  # reported below
            errors.append(exc)

    with client_node(name="second_client") as other:
        threads = [threading.Thread(target=call_all, args=(n,)) for n in (module_ros_node, other)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120)
    assert not errors, errors


def test_no_node_died_and_the_counts(graphs, tally, commands, limits, tmp_path_factory) -> None:
    """The counts of the module; every node process of both graphs still the first one; every
    command the bridge applied in the module within the joint ranges."""
    exits = graphs.exits()
    seen = commands.all()
    beyond = [m.data for m in seen if len(m.data) != 14 or not limits.within_range(m.data)]
    text = tally.table(exits) + (
        f"\n/command: {len(seen)} applied commands seen, {len(beyond)} beyond the joint limits"
    )
    print("\n" + text)
    path = tmp_path_factory.getbasetemp() / "fuzz_counts.txt"
    path.write_text(text + "\n")
    print(f"(written to {path})")
    assert not exits, f"node processes died: {exits}"
    assert not beyond, f"commands beyond the joint limits reached the arms: {beyond[:3]}"
    unanswered = {k: r for k, r in tally.rows.items() if r.answers != r.requests}
    assert not unanswered, unanswered
