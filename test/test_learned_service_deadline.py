"""The learned services' clients (svip_planner.service_models) within a planning call's
deadline: a service that does not answer costs the plan what is left of its deadline, not the
clients' 20 s timeout, and no request is sent once the deadline has passed. The service here
is a real rclpy service of GetSwitchingCondition that answers the clients' probes at once and
holds every real request unanswered (a hung model server)."""

from __future__ import annotations

import threading
import time

import pytest
from rclpy.callback_groups import ReentrantCallbackGroup
from svip_planner.service_models import (
    LearnedServiceError,
    ServiceModelSettings,
    ServiceSkillModels,
)

from svip.planning.deadline import Deadline
from svip.planning.model_set import SkillModelSet
from svip_msgs.srv import CheckFeasibility, GetSwitchingCondition

pytestmark = pytest.mark.graph

TIMEOUT_S = 20.0  # the clients' own timeout (ServiceModelSettings' default)


class HungServer:
    """Answers the probes (no skill) with success false at once; holds real requests."""

    def __init__(self, node, name: str) -> None:
        self.requests = 0
        self.release = threading.Event()
        self.held = threading.Semaphore(0)  # one per real request answered after release
        group = ReentrantCallbackGroup()
        self.services = [
            node.create_service(GetSwitchingCondition, name, self.answer, callback_group=group),
            node.create_service(CheckFeasibility, f"{name}_f", self.answer, callback_group=group),
        ]

    def answer(self, request, response):
        if request.skill:
            self.requests += 1
            self.release.wait(TIMEOUT_S + 5)
            self.held.release()
        response.success, response.message = False, "held"
        return response


@pytest.fixture
def hung(ros_node):
    name = f"hung_switching_{time.monotonic_ns()}"
    server = HungServer(ros_node, name)
    settings = ServiceModelSettings(
        switching_service=name, feasibility_service=f"{name}_f", timeout_s=TIMEOUT_S
    )
    models = ServiceSkillModels(ros_node, "insert", ("peg", "socket"), settings)
    yield server, models
    server.release.set()
    for _ in range(server.requests):  # the held callbacks end before the node goes
        server.held.acquire(timeout=5)


def test_a_hung_service_costs_what_is_left_of_the_deadline(hung):
    server, models = hung
    bounded = SkillModelSet({"insert": models}).within(Deadline.after(2.0)).of("insert")
    t0 = time.monotonic()
    with pytest.raises(LearnedServiceError, match="deadline"):
        bounded.sample_q("insert", 4, seed=0)
    elapsed = time.monotonic() - t0
    assert server.requests == 1  # the request was sent, and the wait for it cut
    assert elapsed < TIMEOUT_S - 5, f"waited {elapsed:.1f} s: the timeout, not the deadline"


def test_no_request_goes_out_once_the_deadline_has_passed(hung):
    server, models = hung
    spent = Deadline(at=0.0, clock=lambda: 1.0)
    with pytest.raises(LearnedServiceError, match="deadline passed"):
        models.within(spent).sample_q("insert", 4, seed=0)
    assert server.requests == 0
    assert models.deadline == Deadline.never()  # the planner's own models stay unbounded
