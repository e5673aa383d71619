"""The learned models of a skill through the graph's learned services: the planner's
SkillModels (svip.planning.streams) as a client of `get_switching_condition` (node
`switching_conditions`) and `check_feasibility` (node `feasibility`), for a planner node whose
`learned_models` parameter is `service`.

Each stream call is one request, all its samples in it: sample_tau asks for the n trajectories
of one object (variables SAMPLE_TAU), sample_q for n configurations (SAMPLE_Q), biop_distance
for the N start configurations against one obstacle. Each request carries the stream's seed,
and the services draw with the code the planner runs in process (svip.learning.skill_models
tau_samples, q_samples; the validator's predict on the same rows), so that the same seed gives
the same samples, hence the same plans, either way; poses travel as quaternions, which moves
their rotation matrices by about 1e-16.

A service that answers success=false (a bad request: a cloud of too few points) raises the
ValueError the models in process raise for it; a service that is not there or does not answer
within the timeout raises LearnedServiceError. The models a planning call uses
(`within(deadline)`, svip.planning.model_set) wait no longer than what is left of that call's
deadline (svip.planning.deadline: every long call in a plan is bounded by it), so a service
that hangs costs a plan its own limit and no more; the default 20 s timeout bounds the wait
where there is no deadline, or less is left of it. A new client's first request is preceded by
probes that the service answers at once (an unknown skill) until one is answered: Fast DDS
drops a reply while the server has not matched the client's reply reader, and a real request
lost that way would cost a whole timeout.
"""

from __future__ import annotations

import copy
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from svip.action_layout import ARM_JOINT_INDICES
from svip.learning.skill_models import check_skill
from svip.planning.deadline import Deadline
from svip.planning.model_set import SkillModelSet
from svip.skills.registry import SkillFolder
from svip_msgs.srv import CheckFeasibility, GetSwitchingCondition
from svip_ros import conversions as conv

# Where the planner's streams get their learned models (the planner node's `learned_models`):
# its own process (svip.learning.skill_models, loaded from each skill's models folder) or the
# graph's learned services.
LEARNED_MODELS = ("in_process", "service")
SKILL_FIELD = "{skill}"  # in a service name: replaced by the skill's name
PROBE_REPLY_S = 1.0  # a probe not answered within this is sent again
# The start configurations' joints as CheckFeasibility finds them by name: the arms' 12.
ARM_JOINT_STATE_NAMES = tuple(conv.JOINT_NAMES[i] for i in ARM_JOINT_INDICES)


class LearnedServiceError(RuntimeError):
    """A learned service is not there or did not answer in time."""


@dataclass(frozen=True)
class ServiceModelSettings:
    """The services' names (SKILL_FIELD in a name is the skill's name: one service per skill)
    and how long to wait for a service to appear and for each reply (wall seconds)."""

    switching_service: str = "get_switching_condition"
    feasibility_service: str = "check_feasibility"
    timeout_s: float = 20.0

    def __post_init__(self) -> None:
        for field, name in (
            ("switching_service", self.switching_service),
            ("feasibility_service", self.feasibility_service),
        ):
            if not name:
                raise ValueError(f"{field}: empty service name")
        if not self.timeout_s > 0:
            raise ValueError(f"the learned services' timeout must be > 0, got {self.timeout_s}")

    def names(self, skill: str) -> tuple[str, str]:
        """The switching-condition and feasibility services of `skill`."""
        return (
            self.switching_service.replace(SKILL_FIELD, skill),
            self.feasibility_service.replace(SKILL_FIELD, skill),
        )


class ServiceClient:
    """One service's client: `call(request)` waits for the service (first call: until it
    answers a probe) and for the reply, each within the timeout."""

    def __init__(self, node: Node, srv_type, name: str, probe, timeout_s: float) -> None:
        self.node, self.name, self.timeout = node, name, timeout_s
        self.probe = probe
        self.client = node.create_client(srv_type, name, callback_group=ReentrantCallbackGroup())
        self.matched = False
        self.requests = 0  # requests answered, the probes aside

    def _send(self, request, timeout: float):
        """The reply, or None when none came within `timeout`."""
        done = threading.Event()
        future = self.client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout):
            self.client.remove_pending_request(future)
            return None
        return future.result()

    def _match(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        if not self.client.wait_for_service(timeout_sec=timeout):
            raise LearnedServiceError(
                f"service {self.name} is not available (is its node running?) within "
                f"{timeout:.1f} s"
            )
        while self._send(self.probe, min(PROBE_REPLY_S, timeout)) is None:
            if time.monotonic() > deadline:
                raise LearnedServiceError(f"service {self.name} answered no probe")
        self.matched = True

    def call(self, request, deadline: Deadline | None = None):
        """The reply of a request answered with success; a ValueError with the service's
        message for one answered with success false. `deadline`: the planning call's; the
        waits (for the service, then the reply) end by it, and a request is not sent once it
        has passed."""
        deadline = deadline if deadline is not None else Deadline.never()
        cut = deadline.left() < self.timeout  # the deadline, not the timeout, ends the wait

        def left() -> float:
            if deadline.passed():
                raise LearnedServiceError(
                    f"{self.name}: the planning call's deadline passed before its reply"
                )
            return deadline.cap(self.timeout)

        if not self.matched:
            self._match(left())
        elif not self.client.wait_for_service(timeout_sec=left()):
            raise LearnedServiceError(f"service {self.name} is gone")
        wait = left()
        reply = self._send(request, wait)
        if reply is None:
            if cut:
                raise LearnedServiceError(
                    f"no reply from {self.name} within the {wait:.1f} s left of the planning "
                    "call's deadline"
                )
            self.matched = False  # a restarted server is matched again before the next request
            raise LearnedServiceError(f"no reply from {self.name} within {self.timeout:.0f} s")
        self.requests += 1
        if not reply.success:
            raise ValueError(f"{self.name}: {reply.message}")
        return reply


class ServiceSkillModels:
    """The SkillModels of one skill (has_tau, sample_tau, sample_q, biop_distance) answered by
    the learned services; `tau_objects`: the objects the skill's switching-condition service
    has a trajectory generator for (the skill folder's, as that node's defaults); `within(d)`:
    the same models, their requests bounded by the deadline `d` (a planning call's)."""

    deadline: Deadline = Deadline.never()

    def __init__(
        self,
        node: Node,
        skill: str,
        tau_objects: Sequence[str],
        settings: ServiceModelSettings | None = None,
    ) -> None:
        self.skill = skill
        self.tau_objects = tuple(tau_objects)
        self.settings = settings or ServiceModelSettings()
        switching, feasibility = self.settings.names(skill)
        timeout = self.settings.timeout_s
        # probes every node answers at once: a skill no node serves
        self.switching = ServiceClient(
            node, GetSwitchingCondition, switching, GetSwitchingCondition.Request(), timeout
        )
        self.feasibility = ServiceClient(
            node, CheckFeasibility, feasibility, CheckFeasibility.Request(), timeout
        )

    def within(self, deadline: Deadline) -> ServiceSkillModels:
        bounded = copy.copy(self)  # the same clients
        bounded.deadline = deadline
        return bounded

    def has_tau(self, obj: str) -> bool:
        return obj in self.tau_objects

    def sample_tau(
        self, obj: str, cloud: np.ndarray, n: int, seed: int, frame: np.ndarray | None = None
    ) -> np.ndarray:
        """(n, K, 4, 4) world gripper poses approaching and grasping `obj`, one SAMPLE_TAU
        request; the cloud's non-finite points are dropped (as in process); `frame` is not
        used (the generator is conditioned on the cloud alone)."""
        if obj not in self.tau_objects:
            raise ValueError(f"no tau generator for '{obj}' (have {sorted(self.tau_objects)})")
        cloud = np.asarray(cloud, dtype=np.float64)
        if cloud.ndim != 2 or cloud.shape[1] != 3:
            raise ValueError(f"cloud of '{obj}' must be (M, 3), got {cloud.shape}")
        cloud = cloud[np.all(np.isfinite(cloud), axis=1)]
        request = GetSwitchingCondition.Request(
            skill=self.skill,
            object_names=[obj],
            object_clouds=[conv.cloud(cloud, None, conv.header(0.0, "world"))],
            num_samples=int(n),
            seed=int(seed),
            variables=GetSwitchingCondition.Request.SAMPLE_TAU,
        )
        reply = self.switching.call(request, self.deadline)
        return np.stack([trajectory_matrices(s, obj) for s in samples(reply, n)])

    def sample_q(self, skill: str, n: int, seed: int) -> np.ndarray:
        """(n, 24): q_pre (left 6, right 6) then q_eff, one SAMPLE_Q request."""
        check_skill(skill, self.skill)
        request = GetSwitchingCondition.Request(
            skill=self.skill,
            num_samples=int(n),
            seed=int(seed),
            variables=GetSwitchingCondition.Request.SAMPLE_Q,
        )
        reply = self.switching.call(request, self.deadline)
        rows = []
        for sample in samples(reply, n):
            q_pre, q_eff, _ = conv.from_switching_condition(sample)
            if q_pre is None:
                raise LearnedServiceError(f"{self.switching.name}: a SAMPLE_Q reply without q")
            rows.append(np.concatenate([q_pre, q_eff]))
        return np.stack(rows)

    def biop_distance(
        self, skill: str, q_start: np.ndarray, position: np.ndarray, feature: np.ndarray
    ) -> np.ndarray:
        """Predicted closest robot-obstacle distance (N,) for start configurations (N, 12)
        against one obstacle, one request."""
        check_skill(skill, self.skill)
        q = np.atleast_2d(np.asarray(q_start, dtype=np.float64))
        if q.shape[1] != len(ARM_JOINT_STATE_NAMES):
            raise ValueError(f"q_start must be (N, {len(ARM_JOINT_STATE_NAMES)}), got {q.shape}")
        request = CheckFeasibility.Request(
            skill=self.skill,
            start_configurations=[conv.joint_state(0.0, ARM_JOINT_STATE_NAMES, row) for row in q],
            obstacles=[conv.obstacle("obstacle", position, feature)],
        )
        reply = self.feasibility.call(request, self.deadline)
        distances = np.asarray(reply.predicted_distance, dtype=np.float64)
        if distances.shape != (len(q),):
            raise LearnedServiceError(
                f"{self.feasibility.name}: {distances.size} distances for {len(q)} "
                "configurations and one obstacle"
            )
        return distances


def samples(reply: Any, n: int) -> list:
    if len(reply.samples) != n:
        raise LearnedServiceError(f"{len(reply.samples)} samples in a reply, {n} asked for")
    return list(reply.samples)


def trajectory_matrices(sample: Any, obj: str) -> np.ndarray:
    """A sample's trajectory of `obj` as gripper poses (K, 4, 4)."""
    trajectories = [t for t in sample.trajectories if t.object == obj]
    if len(trajectories) != 1:
        raise LearnedServiceError(f"a sample with {len(trajectories)} trajectories of {obj}")
    what = f"trajectory of '{obj}'"
    return np.stack([conv.matrix_from_pose(p, what) for p in trajectories[0].poses])


def service_model_set(
    node: Node, folders: Sequence[SkillFolder], settings: ServiceModelSettings
) -> SkillModelSet:
    """The SkillModelSet of the skills of `folders`, each through its services; several skills
    need SKILL_FIELD in both service names (one node serves one skill)."""
    if len(folders) > 1:
        for field, name in (
            ("switching_service", settings.switching_service),
            ("feasibility_service", settings.feasibility_service),
        ):
            if SKILL_FIELD not in name:
                raise ValueError(
                    f"{field} '{name}': the planner plans with "
                    f"{', '.join(f.name for f in folders)}, one service each: put {SKILL_FIELD} "
                    "in the name"
                )
    return SkillModelSet(
        {f.name: ServiceSkillModels(node, f.name, f.tau_objects, settings) for f in folders}
    )


__all__ = [
    "LEARNED_MODELS",
    "LearnedServiceError",
    "ServiceModelSettings",
    "ServiceSkillModels",
    "service_model_set",
]
