"""Graph test: docs/interfaces.md, the integrator's reference, against the running graph.

The graph is config/graphs/cell.yaml, its learned services included, with the bridge
lock-stepped (as the main job runs it), each node its own process started by `svip launch`;
config/graphs/learned_services.yaml runs two of its nodes alone.
The node tables of the reference (role, name, type, QoS) are compared with rclpy's graph
introspection in both directions: every documented interface exists on its node with that
type (and, for a topic, that reliability and durability), and every interface of the graph's
nodes is documented (ROS's own parameter and type-description services, /rosout and
/parameter_events aside). The label and shape_feature tables are checked against the code,
the labels of a live /perception/points against the label table, and every client example of
docs/examples/ is run once against the graph: it must exit 0 and print the expected reply.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass

import numpy as np
import pytest
import yaml
from conftest import ROOT, Inbox, launched, wait_for
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2

from svip.cell.objects import object_registry
from svip.collision import Shape
from svip.perception.labels import label_names
from svip_ros import conversions as conv
from svip_ros.qos import SENSOR

pytestmark = pytest.mark.graph

DOC = ROOT / "docs" / "interfaces.md"
EXAMPLES = ROOT / "docs" / "examples"
GRAPHS = ("cell.yaml", "learned_services.yaml")  # the first runs every node of both
ROLES = ("publisher", "subscriber", "service", "action", "service client", "action client")
BUILTIN_TOPICS = {"/rosout", "/parameter_events"}
BUILTIN_SERVICES = {
    "describe_parameters",
    "get_parameter_types",
    "get_parameters",
    "list_parameters",
    "set_parameters",
    "set_parameters_atomically",
    "get_type_description",
}
ACTION_PART = re.compile(
    r"^(?P<name>.+)/_action/(?P<part>send_goal|get_result|cancel_goal|feedback|status)$"
)
ACTION_TYPE = re.compile(r"^(?P<type>.+/action/\w+?)_(SendGoal|GetResult|FeedbackMessage)$")
SERVER_PARTS = {"send_goal", "get_result", "cancel_goal", "feedback", "status"}
RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best effort": ReliabilityPolicy.BEST_EFFORT}
DURABILITY = {
    "volatile": DurabilityPolicy.VOLATILE,
    "transient local": DurabilityPolicy.TRANSIENT_LOCAL,
}


# -- the reference ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Row:
    node: str
    role: str
    name: str
    type: str
    qos: str  # a profile of the QoS table, or "" (services, actions)


@dataclass(frozen=True)
class Reference:
    rows: tuple[Row, ...]
    qos: dict[str, tuple[ReliabilityPolicy, DurabilityPolicy]]
    labels: dict[int, str]
    features: dict[str, str]  # shape kind -> the documented layout, e.g. "[1, 0, half_x, ...]"
    examples: dict[str, set[str]]  # script -> the names it calls

    def nodes(self) -> set[str]:
        return {r.node for r in self.rows}


def cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def ticked(cell: str) -> list[str]:
    return re.findall(r"`([^`]+)`", cell)


def parse_reference(text: str) -> Reference:
    """The tables of docs/interfaces.md; a malformed row of a known table fails the test."""
    rows, qos, labels, features, examples = [], {}, {}, {}, {}
    section = node = None
    for number, line in enumerate(text.splitlines(), 1):
        where = f"docs/interfaces.md:{number}"
        if line.startswith("## "):
            section, node = line[3:].strip(), None
        elif line.startswith("### "):
            names = ticked(line)
            node = names[0] if section and section.startswith("The ") and names else None
        if not line.startswith("|") or line.startswith("|---"):
            continue
        row = cells(line)
        if row[0] in ("role", "QoS", "label", "shape", "script"):
            continue  # a header
        if node is not None and section.startswith("The "):
            assert row[0] in ROLES, f"{where}: unknown role {row[0]!r}"
            (name,), (kind,) = ticked(row[1]), ticked(row[2])
            profile = ticked(row[3])
            rows.append(Row(node, row[0], name, kind, profile[0] if profile else ""))
        elif section == "QoS profiles":
            qos[ticked(row[0])[0]] = (RELIABILITY[row[1]], DURABILITY[row[2]])
        elif section == "Labels":
            labels[int(row[0])] = ticked(row[1])[0]
        elif section == "Requests and replies" and row[0] in ("box", "cylinder", "sphere"):
            features[row[0]] = ticked(row[1])[0]
        elif section == "Client examples":
            examples[ticked(row[0])[0].split()[0]] = set(ticked(row[1]))
    return Reference(tuple(rows), qos, labels, features, examples)


@pytest.fixture(scope="module")
def reference() -> Reference:
    return parse_reference(DOC.read_text())


def test_the_reference_parses_and_names_every_node_of_the_graph_files(reference):
    assert len(reference.rows) > 40 and set(reference.qos) >= {"SENSOR", "RELIABLE", "COMMAND"}
    graph_nodes = {n["name"] for g in GRAPHS for n in graph_spec(g)["nodes"]}
    assert graph_nodes == {n["name"] for n in graph_spec(GRAPHS[0])["nodes"]}
    # the monitor's process has a second node, its sub-goal server; the runner's and the
    # planner's, their inputs (svip_ros.input_node); these, their readers on demand
    # (svip_ros.on_demand)
    inputs = {"scene_graph_monitor_subgoals", "policy_runner_inputs", "planner_inputs"}
    on_demand = ("perception", "scene_graph_monitor", "policy_runner", "switching_conditions")
    inputs |= {f"{n}_on_demand" for n in (*on_demand, "planner")}
    assert reference.nodes() == graph_nodes | inputs
    for row in reference.rows:
        assert row.name.startswith("/"), row
        assert row.role not in ("publisher", "subscriber") or row.qos in reference.qos, row


def test_the_label_table_is_the_code(reference):
    """svip.perception.labels.Label and config/objects.yaml's labels, number for number."""
    assert reference.labels == label_names(object_registry())


def test_the_shape_feature_table_is_the_code(reference):
    """Shape.feature of each kind, with distinct sizes standing for the documented names."""
    sizes = {"box": (0.1, 0.2, 0.3), "cylinder": (0.1, 0.2), "sphere": (0.1,)}
    names = {
        "box": ("half_x", "half_y", "half_z"),
        "cylinder": ("radius", "half_height"),
        "sphere": ("radius",),
    }
    assert set(reference.features) == set(sizes)
    for kind, layout in reference.features.items():
        values = dict(zip(names[kind], sizes[kind], strict=True))
        documented = [float(values.get(v, v)) for v in layout.strip("[]").split(", ")]
        feature = Shape(kind, sizes[kind], np.zeros(3), np.eye(3)).feature
        np.testing.assert_array_equal(feature, documented, err_msg=kind)
        assert len(feature) == conv.OBSTACLE_FEATURE_DIM


def test_every_service_and_action_has_a_client_example(reference):
    # example_client.py is the module the examples share, not an example
    scripts = {p.name for p in EXAMPLES.glob("*.py")} - {"example_client.py"}
    assert set(reference.examples) == scripts
    assert set(EXAMPLE_RUNS) == scripts
    served = {r.name for r in reference.rows if r.role in ("service", "action")}
    called = set().union(*reference.examples.values())
    assert served <= called, f"no client example calls {sorted(served - called)}"


# -- the running graph ------------------------------------------------------------------------


def graph_spec(name: str) -> dict:
    return yaml.safe_load((ROOT / "config" / "graphs" / name).read_text())


def interfaces_graph() -> str:
    """cell.yaml, the learned services among its nodes, its bridge lock-stepped and commands
    clipped (as the main job runs it)."""
    nodes = graph_spec(GRAPHS[0])["nodes"]
    for n in nodes:
        if n["name"] == "sim_bridge":
            n["parameters"] = {**n.get("parameters", {}), "mode": "lockstep", "on_limit": "clip"}
    return yaml.safe_dump({"graph": {"name": "interfaces-test"}, "nodes": nodes})


@pytest.fixture(scope="module")
def graph(ros_domain, tmp_path_factory):
    started = time.monotonic()
    with launched(interfaces_graph(), tmp_path_factory.mktemp("graph")) as handle:
        handle.started = started
        yield handle
    print(f"interfaces graph up and down in {time.monotonic() - started:.1f} s")


def discovered(node, names: set[str]) -> tuple[set[Row], dict[tuple[str, str, str], set[str]]]:
    """The interfaces of the nodes `names` as the ROS graph shows them (QoS left empty), and
    the parts seen of each action (node, role, name) -> {send_goal, ..., status}."""
    rows: set[Row] = set()
    parts: dict[tuple[str, str, str], set[str]] = {}

    def add(owner: str, role: str, name: str, types: list[str], action_role: str) -> None:
        part = ACTION_PART.match(name)
        if part is None:
            rows.update(Row(owner, role, name, t, "") for t in types)
            return
        key = (owner, action_role, part["name"])
        parts.setdefault(key, set()).add(part["part"])
        for t in types:
            kind = ACTION_TYPE.match(t)
            if kind is not None:
                rows.add(Row(owner, action_role, part["name"], kind["type"], ""))

    for owner, namespace in node.get_node_names_and_namespaces():
        if owner not in names:
            continue
        own_services = {f"{namespace.rstrip('/')}/{owner}/{s}" for s in BUILTIN_SERVICES}
        by_node = (
            (node.get_publisher_names_and_types_by_node, "publisher", "action"),
            (node.get_subscriber_names_and_types_by_node, "subscriber", "action client"),
            (node.get_service_names_and_types_by_node, "service", "action"),
            (node.get_client_names_and_types_by_node, "service client", "action client"),
        )
        for query, role, action_role in by_node:
            for name, types in query(owner, namespace):
                if name not in BUILTIN_TOPICS and name not in own_services:
                    add(owner, role, name, types, action_role)
    return rows, parts


def untyped(rows) -> set[Row]:
    return {Row(r.node, r.role, r.name, r.type, "") for r in rows}


STILL_S = 20.0  # a graph whose interfaces have not changed this long is compared as it is


def settled(node, expected: set[Row], names: set[str], timeout: float):
    """The graph's rows and action parts once every documented interface is there (each action
    whole), or once every documented node is there and nothing has changed for STILL_S (a
    mistake in the reference is reported then, not after the whole timeout)."""
    deadline = time.monotonic() + timeout
    last, since = None, time.monotonic()
    while True:
        rows, parts = discovered(node, names)
        whole = all(p == SERVER_PARTS for p in parts.values())
        if expected <= rows and whole:
            return rows, parts
        now = time.monotonic()
        state = (frozenset(rows), frozenset((k, frozenset(v)) for k, v in parts.items()))
        if state != last:
            last, since = state, now
        elif now - since > STILL_S and names <= {r.node for r in rows}:
            return rows, parts
        if now > deadline:
            return rows, parts
        time.sleep(0.2)


def test_the_graph_has_every_documented_interface_and_no_other(module_ros_node, graph, reference):
    node = module_ros_node
    expected = untyped(reference.rows)
    rows, parts = settled(node, expected, reference.nodes(), timeout=180)
    since = time.monotonic() - graph.started
    print(f"{len(rows)} interfaces of {len(reference.nodes())} nodes, {since:.1f} s after launch")
    problems = [f"documented, not in the graph: {r}" for r in sorted(expected - rows, key=str)]
    problems += [f"in the graph, not documented: {r}" for r in sorted(rows - expected, key=str)]
    problems += [f"action {k}: only {sorted(v)}" for k, v in parts.items() if v != SERVER_PARTS]
    # topics: the reliability and durability each endpoint was created with
    for row in reference.rows:
        if row.role not in ("publisher", "subscriber") or untyped([row]) - rows:
            continue
        if row.role == "publisher":
            infos = node.get_publishers_info_by_topic(row.name)
        else:
            infos = node.get_subscriptions_info_by_topic(row.name)
        want = reference.qos[row.qos]
        for info in (i for i in infos if i.node_name == row.node):
            got = (info.qos_profile.reliability, info.qos_profile.durability)
            if got != want:
                problems.append(f"QoS of {row}: the graph has {got[0].name}, {got[1].name}")
    assert not problems, "docs/interfaces.md and the graph differ:\n" + "\n".join(problems)


def test_the_cloud_carries_only_documented_labels(module_ros_node, graph, reference):
    inbox = Inbox(module_ros_node, PointCloud2, "perception/points", SENSOR)
    msg = wait_for(inbox.latest, 120, "a /perception/points cloud")
    assert msg.header.frame_id == "world"
    _, labels = conv.from_cloud(msg)
    by_name = {name: value for value, name in reference.labels.items()}
    seen = set(np.unique(labels).tolist())
    assert seen <= set(reference.labels) - {by_name["background"]}, seen
    assert {by_name["peg"], by_name["socket"], by_name["table"]} <= seen, seen


# -- the client examples ----------------------------------------------------------------------

# script -> (arguments, lines its output must have), in the order they run: the cell is reset
# first, the policy (which moves the arms) runs last.
EXAMPLE_RUNS: dict[str, tuple[list[str], list[str]]] = {
    "reset_cell.py": (["--setup", "xyh-ood", "--seed", "3"], ["message: reset to xyh-ood seed 3"]),
    "get_cell_status.py": ([], ["success: True", "setup: xyh-ood", "seed: 3"]),
    "wait_for_subgoal.py": (["--condition", "(HandEmpty left)", "--deadline", "10"],
                            ["success: True", "message: (HandEmpty left) holds"]),
    "get_switching_condition.py": (["--samples", "2"], ["success: True", "sample 1:"]),
    "check_feasibility.py": ([], ["success: True", "configuration 0: safe"]),
    "plan_task.py": ([], ["success: True", "goal: (DoneBiOp insert)", "insert (learned skill)"]),
    "execute_plan.py": (["--goal", "(On peg table)"], ["success: True", "message: goal reached"]),
    "judge_trial.py": ([], ["success: True", "trial_success: False"]),
    "save_snapshot.py": (["--path", "{tmp}/scene.png"], ["success: True", "message: wrote "]),
    "run_skill.py": (["--deadline", "0.5"], ["timed_out: True", "reason: deadline"]),
}  # fmt: skip


def test_every_client_example_answers(graph, tmp_path):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}  # the module's ROS_DOMAIN_ID
    times = {}
    for script, (args, expected) in EXAMPLE_RUNS.items():
        command = [sys.executable, str(EXAMPLES / script), *(a.format(tmp=tmp_path) for a in args)]
        started = time.monotonic()
        done = subprocess.run(
            command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240
        )
        times[script] = time.monotonic() - started
        out = done.stdout
        assert done.returncode == 0, f"{script} exited {done.returncode}:\n{out}\n{done.stderr}"
        lines = out.splitlines()
        for text in expected:
            assert any(text in line for line in lines), f"{script}: no {text!r} in\n{out}"
    assert (tmp_path / "scene.png").stat().st_size > 0
    print("examples: " + ", ".join(f"{s} {t:.1f} s" for s, t in times.items()))
