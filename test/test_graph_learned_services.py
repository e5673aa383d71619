"""Graph test: the planner's streams through the learned services plan what the models in the
planner's own process plan.

The two services run as config/graphs/cell.yaml starts them (its switching_conditions and
feasibility entries: the shipped checkpoints), each its own process started by `svip launch`,
beside cell.yaml's bridge (lock-stepped), perception and planner node, the planner's
learned_models `service`: plan_task plans through the services. In this process two planners
plan the same perceived scene with the same seed: one with the skill's models loaded here (the
planner node's learned_models `in_process`), one whose models are svip_planner.service_models
clients of the services (learned_models `service`). Every draw the streams made (sample_tau,
sample_q, biop_distance), recorded on both, must agree in order and value, each one a single
request to the services; the plans must agree in skeleton, arguments and every value of their
steps. OMPL's random generator is seeded once per process (svip.planning.motion), so the joint
paths of the free and holding motions of two plans made in one process differ: those paths are
compared by their ends.
"""

from __future__ import annotations

import contextlib
from collections import defaultdict

import numpy as np
import pytest
import yaml
from conftest import ROOT, call_service, launched
from svip_planner.service_models import ServiceModelSettings, service_model_set

from svip.cell.bridge import CellBridge
from svip.execution.cell import InProcessCell
from svip.planning.assembly import PlannerSources, build_planner
from svip_msgs.srv import PlanTask, ResetCell

pytestmark = pytest.mark.graph

SERVICES = ("switching_conditions", "feasibility")
NODES = ("sim_bridge", "perception", *SERVICES, "planner")  # what plan_task needs
OVERRIDES = {
    "sim_bridge": {"mode": "lockstep", "on_limit": "clip"},
    "planner": {"switching": "learned", "learned_models": "service"},
}
DRAWS = ("sample_tau", "sample_q", "biop_distance")
DRAW_ATOL = 1e-9  # poses travel as quaternions: their rotations move by about 1e-16
VALUE_ATOL = 1e-6  # IK from those poses


def services_graph() -> str:
    """The learned services of config/graphs/cell.yaml, as it configures them, and the nodes
    of it that plan_task needs, the planner's models served by the services."""
    cell = yaml.safe_load((ROOT / "config" / "graphs" / "cell.yaml").read_text())
    nodes = [n for n in cell["nodes"] if n["name"] in NODES]
    assert [n["name"] for n in nodes] == list(NODES), "cell.yaml runs both learned services"
    for n in nodes:
        n["parameters"] = {**n.get("parameters", {}), **OVERRIDES.get(n["name"], {})}
    return yaml.safe_dump({"graph": {"name": "learned-services-test"}, "nodes": nodes})


@pytest.fixture(scope="module")
def services(tmp_path_factory):
    with launched(services_graph(), tmp_path_factory.mktemp("graph")) as handle:
        yield handle


class Recorder:
    """Every draw a planner's streams make of its skill's models, in order: (method, output)."""

    def __init__(self, planner) -> None:
        self.draws: list[tuple[str, np.ndarray]] = []
        for name in planner.models.names:
            models = planner.models.of(name)
            for method in DRAWS:
                real = getattr(models, method)

                def record(*args, _real=real, _method=method, **kwargs):
                    out = _real(*args, **kwargs)
                    self.draws.append((_method, np.array(out)))
                    return out

                setattr(models, method, record)

    def count(self, method: str) -> int:
        return sum(1 for m, _ in self.draws if m == method)


@pytest.fixture(scope="module")
def planners(services, module_ros_node):
    """(in process, through the services), each with a Recorder of its draws."""
    sources = PlannerSources(switching="learned")
    settings = ServiceModelSettings(timeout_s=60.0)
    local = build_planner(sources)
    remote = build_planner(
        sources, service_model_set(module_ros_node, sources.skill_folders(), settings)
    )
    return (local, Recorder(local)), (remote, Recorder(remote))


def perceived_scene(setup: str, seed: int):
    with contextlib.closing(CellBridge(setup, seed, on_limit="clip")) as bridge:
        return InProcessCell(bridge).observe()[0]


def assert_same_value(a, b, where: str) -> None:
    if isinstance(a, dict):
        assert sorted(a) == sorted(b), where
        for key in a:
            assert_same_value(a[key], b[key], f"{where}[{key}]")
    elif isinstance(a, np.ndarray) and a.ndim == 2 and a.shape[1] == 6:  # an OMPL joint path
        np.testing.assert_allclose(a[[0, -1]], b[[0, -1]], atol=VALUE_ATOL, err_msg=where)
    elif hasattr(a, "matrix"):  # a gripper pose of an approach (svip.cell.kinematics.Pose)
        assert_same_value(a.matrix, b.matrix, where)
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_value(x, y, f"{where}[{i}]")
    else:
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=VALUE_ATOL, err_msg=where)


@pytest.mark.parametrize("setup, seed", [("xyh-ood", 3), ("unsafe", 0)])
def test_the_same_seed_plans_the_same_through_the_services(planners, setup, seed) -> None:
    (local, local_draws), (remote, remote_draws) = planners
    scene = perceived_scene(setup, seed)
    clients = remote.models.of("insert")
    requests = (clients.switching.requests, clients.feasibility.requests)
    local_draws.draws.clear()
    remote_draws.draws.clear()
    mine = local.plan(scene, None, None, seed=seed)
    theirs = remote.plan(scene, None, None, seed=seed)
    assert mine.solved and theirs.solved, (mine.reason, theirs.reason)
    print(
        f"{setup} {seed}: {' '.join(mine.plan.skeleton())}; in process "
        f"{mine.planning_time:.2f} s, through the services {theirs.planning_time:.2f} s"
    )

    # the draws: one request each, all the samples of a stream call in it, the same numbers
    assert [m for m, _ in local_draws.draws] == [m for m, _ in remote_draws.draws]
    pairs = zip(local_draws.draws, remote_draws.draws, strict=True)
    for k, ((method, a), (_, b)) in enumerate(pairs):
        assert a.shape == b.shape, (k, method)
        np.testing.assert_allclose(a, b, atol=DRAW_ATOL, err_msg=f"draw {k} ({method})")
    tau_batch = remote.settings.tau_batch
    assert all(a.shape[0] == tau_batch for m, a in remote_draws.draws if m == "sample_tau")
    assert remote_draws.count("sample_tau") > 0 and remote_draws.count("sample_q") > 0
    sent = (
        clients.switching.requests - requests[0],
        clients.feasibility.requests - requests[1],
    )
    draws = (
        remote_draws.count("sample_tau") + remote_draws.count("sample_q"),
        remote_draws.count("biop_distance"),
    )
    assert sent == draws, f"requests {sent} for draws {draws}"
    if setup == "unsafe":  # the pole is in the insertion's way: the validator was asked
        assert draws[1] > 0

    # the plans
    assert mine.plan.skeleton() == theirs.plan.skeleton()
    for i, (a, b) in enumerate(zip(mine.plan.steps, theirs.plan.steps, strict=True)):
        assert (a.kind, a.action, a.arguments) == (b.kind, b.action, b.arguments), i
        assert_same_value(a.values, b.values, f"step {i} {a.label}")


def test_a_bad_cloud_is_the_same_error_either_way(planners) -> None:
    (local, _), (remote, _) = planners
    few = np.random.default_rng(0).uniform(-0.01, 0.01, (3, 3)) + np.array([0.0, 0.5, 0.02])
    messages = defaultdict(str)
    for name, planner in (("in process", local), ("service", remote)):
        with pytest.raises(ValueError, match="peg") as raised:
            planner.models.of("insert").sample_tau("peg", few, 2, seed=0)
        messages[name] = str(raised.value)
    assert "too few" in messages["in process"]
    assert "at least" in messages["service"], messages["service"]


def test_the_planner_node_plans_through_the_services(module_ros_node, services, planners):
    """plan_task of the node whose learned_models is `service`: its plan is the skeleton the
    planner in this process finds for the cell as reset (xyh-ood 3: the same for any hash
    order of the search)."""
    (local, _), _ = planners
    node = module_ros_node
    reset = call_service(node, ResetCell, "reset_cell", ResetCell.Request(setup="xyh-ood", seed=3))
    assert reset.success, reset.message
    reply = call_service(node, PlanTask, "plan_task", PlanTask.Request(seed=3), timeout=120)
    assert reply.success, reply.message
    expected = local.plan(perceived_scene("xyh-ood", 3), None, None, seed=3).plan.skeleton()
    assert reply.message.endswith(" ".join(expected)), (reply.message, expected)
    assert "planner ready: switching learned (service)" in services.node_log("planner")
