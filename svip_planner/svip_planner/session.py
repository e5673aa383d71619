"""A node graph started through the launcher plus a client node that talks to it: reset the
cell, plan, execute, read the cell's status, save a picture. Used by the main job, by
`svip eval --ros` and by `svip bench faults`.

The session applies the graph's exit policies while it runs (a thread of the supervisor's: a
node with `on_exit: restart` comes back; one whose death stops the graph makes every later call
fail naming it). A planner that dies while execute_plan runs takes its goal with it (no result
of it will come): the session sends the same goal again to the restarted planner, up to
`resubmits` times per call (default once; 0: the call ends at once, PlannerLost), once the
planner serves again and the bridge runs no trajectory; the restarted planner plans from the
scene as it sees it then. The result is the last goal's (its steps, replans and planning time
are its own), its message saying the goal was sent again. A goal sent with its plan (the main
job's, planned by plan_task) is sent again without it: the plan's first steps may have run.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

import rclpy
from rclpy.executors import MultiThreadedExecutor

from svip.launch import GraphSpec, Supervisor, domains, load_graph
from svip_msgs.action import ExecutePlan
from svip_msgs.srv import GetCellStatus, JudgeTrial, PlanTask, ResetCell, SaveSnapshot
from svip_ros.actions import LockedActionClient

RETRY_S = 10.0  # an idempotent request (reset, status, referee) unanswered this long is resent
PROBE_GOAL = "(Levitate peg)"  # a goal the planner refuses at once (an unknown predicate)


def with_parameters(spec: GraphSpec, overrides: dict[str, dict[str, Any]]) -> GraphSpec:
    """The graph with parameters of named nodes overridden (ValueError for an unknown node)."""
    names = {n.name for n in spec.nodes}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f"graph {spec.name}: no node {unknown} (has {sorted(names)})")
    nodes = tuple(
        replace(n, parameters={**n.parameters, **overrides.get(n.name, {})}) for n in spec.nodes
    )
    return replace(spec, nodes=nodes)


class PlannerLost(RuntimeError):
    """The planner exited while execute_plan ran, and its goal is not sent again."""


class GraphSession:
    def __init__(
        self,
        spec: GraphSpec | str,
        log_dir: Path,
        output: TextIO | None = None,
        timeout_s: float = 120.0,
        hosts: list[str] | None = None,
        resubmits: int = 1,
    ) -> None:
        # a free domain of this host, held while this process lives (later sessions of it reuse
        # it); one set in the environment is taken as given, with a warning when in use
        warning = None
        if os.environ.get("ROS_DOMAIN_ID", "").strip():
            given = os.environ["ROS_DOMAIN_ID"].strip()
            if given.isdigit():
                remedy = "unset ROS_DOMAIN_ID to have a free one picked"
                warning = domains.hold_given_domain(int(given), remedy)
        else:
            os.environ["ROS_DOMAIN_ID"] = str(domains.hold_free_domain())
        spec = load_graph(spec) if isinstance(spec, str) else spec
        # the nodes started here (`hosts`: svip.launch.spec's GraphSpec.on_hosts); the client
        # node of this process discovers the graph as its nodes do
        self.spec = spec.on_hosts(hosts)
        os.environ.update(self.spec.discovery_env())
        self.timeout = timeout_s
        if resubmits < 0:
            raise ValueError(f"resubmits must be >= 0, got {resubmits}")
        self.resubmits = resubmits  # execute_plan goals sent again after the planner's death
        self.supervisor = Supervisor(self.spec, log_dir, output=output)
        if warning:
            self.supervisor.say(warning)
        self.context = None
        self._closing = threading.Event()
        self._watcher: threading.Thread | None = None

    # -- life cycle -------------------------------------------------------------------------
    def __enter__(self) -> GraphSession:
        self.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def start(self) -> None:
        self.supervisor.start()
        # the nodes it restarts die with this thread (parent-death signal): it lives until close
        self._closing.clear()
        self._watcher = threading.Thread(
            target=self.supervisor.watch, args=(self._closing,), daemon=True
        )
        self._watcher.start()
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"svip_client_{os.getpid()}", context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()
        self.execute_client = LockedActionClient(self.node, ExecutePlan, "execute_plan")

    def close(self) -> None:
        if self.context is not None:
            self.executor.shutdown()
            self.node.destroy_node()
            self.context.try_shutdown()
            self._thread.join(timeout=5)
            self.context = None
        self._closing.set()
        if self._watcher is not None:
            self._watcher.join(timeout=5)
            self._watcher = None
        self.supervisor.stop()

    def exit_codes(self) -> list[str]:
        return [f"{name} {p.exit_code}" for name, p in self.supervisor.nodes.items()]

    def check_alive(self) -> None:
        """RuntimeError naming the node whose death stopped the graph (by its exit policy); a
        node being restarted is not an error (its calls wait for it)."""
        failed = self.supervisor.failed_node
        if failed is not None:
            code = self.supervisor.nodes[failed].exit_code
            raise RuntimeError(
                f"node {failed} exited (code {code}) and the graph cannot serve without it "
                f"(see {self.supervisor.log_dir})"
            )

    def pid(self, name: str) -> int | None:
        """The process id of node `name` now (None while it is down)."""
        process = self.supervisor.nodes[name].process
        return process.pid if process is not None and process.poll() is None else None

    def wait_ready(self) -> None:
        """Until the bridge's reset_cell and the planner's execute_plan answer."""
        client = self.node.create_client(ResetCell, "reset_cell")
        try:
            self._wait(client.service_is_ready, self.timeout, "service reset_cell")
        finally:
            self.node.destroy_client(client)
        self._wait(self.execute_client.server_is_ready, self.timeout, "action execute_plan")

    def wait_serving(self, timeout: float | None = None) -> None:
        """Until every node runs and the bridge and the planner answer: reset_cell's service is
        seen and an execute_plan goal the planner refuses at once (PROBE_GOAL) is answered,
        sent again every RETRY_S (the first requests to a restarted node may be lost)."""
        timeout = timeout or self.timeout
        deadline = time.monotonic() + timeout

        def down() -> list[str]:
            return [n for n in self.supervisor.nodes if self.pid(n) is None]

        self._wait(lambda: not down(), timeout, "every node running again")
        self.wait_ready()
        while True:
            sent = self.execute_client.send_goal_async(ExecutePlan.Goal(goal=PROBE_GOAL))
            left = deadline - time.monotonic()
            try:
                self._wait(sent.done, max(0.1, min(RETRY_S, left)), "execute_plan's answer")
            except TimeoutError:
                if time.monotonic() >= deadline:
                    raise
                continue
            handle = sent.result()
            if handle.accepted:
                result = handle.get_result_async()
                self._wait(result.done, max(0.1, deadline - time.monotonic()), "probe result")
            return

    # -- calls ------------------------------------------------------------------------------
    def _wait(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            self.check_alive()
            if time.monotonic() > deadline:
                raise TimeoutError(f"no {what} within {timeout:.0f} s")
            time.sleep(0.02)

    def call(
        self,
        srv_type,
        name: str,
        request,
        timeout: float | None = None,
        attempt_s: float | None = None,
    ):
        """The service's reply within `timeout`. With `attempt_s` (idempotent services only) a
        request unanswered that long is sent again: a server that has just (re)started drops
        the reply to a client it has not matched yet."""
        timeout = timeout or self.timeout
        deadline = time.monotonic() + timeout
        client = self.node.create_client(srv_type, name)
        try:
            self._wait(client.service_is_ready, timeout, f"service {name}")
            while True:
                future = client.call_async(request)
                left = max(0.0, deadline - time.monotonic())
                try:
                    self._wait(future.done, min(attempt_s or left, left), f"reply from {name}")
                    return future.result()
                except TimeoutError:
                    if time.monotonic() >= deadline:
                        raise TimeoutError(f"no reply from {name} within {timeout:.0f} s") from None
                    client.remove_pending_request(future)
        finally:
            self.node.destroy_client(client)

    def reset(self, setup: str, seed: int) -> ResetCell.Response:
        request = ResetCell.Request(setup=setup, seed=seed)
        return self.call(ResetCell, "reset_cell", request, attempt_s=RETRY_S)

    def status(self) -> GetCellStatus.Response:
        request = GetCellStatus.Request()
        return self.call(GetCellStatus, "get_cell_status", request, attempt_s=RETRY_S)

    def judge(self, goal: str = "", regions: tuple[str, ...] = ()) -> JudgeTrial.Response:
        """The bridge's referee on the trial since the last reset (evaluation only)."""
        request = JudgeTrial.Request(goal=goal, regions=list(regions))
        reply = self.call(JudgeTrial, "referee/judge_trial", request, attempt_s=RETRY_S)
        if reply is None or not reply.success:
            raise RuntimeError(f"referee/judge_trial: {getattr(reply, 'message', 'no reply')}")
        return reply

    def plan(self, goal: str, seed: int = 0, timeout: float = 0.0) -> PlanTask.Response:
        request = PlanTask.Request(goal=goal, seed=seed, timeout=timeout)
        return self.call(PlanTask, "plan_task", request, self.timeout + timeout)

    def snapshot(self, path: Path) -> SaveSnapshot.Response:
        return self.call(SaveSnapshot, "save_snapshot", SaveSnapshot.Request(path=str(path)))

    def execute(
        self,
        goal: str = "",
        seed: int = 0,
        on_feedback: Callable[[ExecutePlan.Feedback], None] | None = None,
        timeout: float = 600.0,
        plan=None,
    ) -> ExecutePlan.Result:
        """execute_plan's result within `timeout` (for every goal sent together); the goal
        sent again after the planner's death (see the module docstring)."""
        deadline = time.monotonic() + timeout
        sent_again = 0
        while True:
            try:
                result = self._execute_once(goal, seed, on_feedback, deadline, plan)
                break
            except PlannerLost as exc:
                if sent_again >= self.resubmits:
                    raise
                sent_again += 1
                plan = None  # its first steps may have run: the restarted planner plans anew
                self.supervisor.say(
                    f"{exc}: sending it again to the restarted planner "
                    f"({sent_again} of {self.resubmits})"
                )
                self._wait_planner_back(deadline)
        if sent_again:
            times = "once" if sent_again == 1 else f"{sent_again} times"
            result.message += f" (the goal sent again {times} after the planner's death)"
        return result

    def _wait_planner_back(self, deadline: float) -> None:
        """Until the restarted planner serves (wait_serving) and the bridge runs no trajectory
        (one the dead planner sent runs to its end: a plan from the arms moving under it
        would start where they no longer are)."""
        left = max(1.0, deadline - time.monotonic())
        self.wait_serving(min(self.timeout, left))
        self._wait(lambda: not self.status().busy_arms, min(self.timeout, left), "arms at rest")

    def _execute_once(self, goal, seed, on_feedback, deadline: float, plan) -> ExecutePlan.Result:
        self._wait(self.execute_client.server_is_ready, self.timeout, "action execute_plan")
        request = ExecutePlan.Goal(goal=goal, seed=seed)
        if plan is not None:
            request.plan = plan
        callback = (lambda f: on_feedback(f.feedback)) if on_feedback else None
        planner = self.supervisor.nodes.get("planner")
        served_by = planner.process if planner is not None else None

        def planner_gone() -> bool:
            # the goal is the planner process's: restarted, it will never answer
            if served_by is not None and served_by.poll() is not None:
                raise PlannerLost(
                    f"the planner exited (code {served_by.returncode}) during execute_plan: "
                    "its goal is lost"
                )
            return False

        sent = self.execute_client.send_goal_async(request, feedback_callback=callback)
        self._wait(lambda: sent.done() or planner_gone(), self.timeout, "execute_plan acceptance")
        handle = sent.result()
        if not handle.accepted:
            raise RuntimeError("execute_plan refused the goal")
        result = handle.get_result_async()
        left = deadline - time.monotonic()
        self._wait(lambda: result.done() or planner_gone(), left, "execute_plan result")
        return result.result().result


def step_label(step) -> str:
    """A svip_msgs/PlanStep as the core writes a step (svip.planning.tamp.PlanStep.label)."""
    args = dict(a.split("=", 1) for a in step.arguments if "=" in a)
    shown = [args[k] for k in ("?h", "?o") if k in args]
    return f"{step.action}({','.join(shown)})" if shown else step.action
