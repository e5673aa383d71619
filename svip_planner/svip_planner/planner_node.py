"""The planner node (node `planner`): the SViP TAMP planner and the executive over the graph.

Service plan_task (svip_msgs/srv/PlanTask: goal, timeout at most max_plan_timeout_s, seed
0..svip.seeds.MAX_SEED): plans for a goal formula
such as "(DoneBiOp insert)" or "(and (DoneBiOp insert) (On peg table))" from the scene as
perceived now (perception/points + perception/objects, joint_states) and answers the plan's
typed steps (kind, action, arguments, the observable sub-goal of each step, the planned joint
paths as trajectories). A goal with a syntax error, an unknown predicate or an unknown object
is answered with success false and what is wrong; "no plan" names why the search ended.

Action execute_plan (svip_msgs/action/ExecutePlan: goal, plan, max_replans, seed): runs the
core Executive through RosCell (trajectories to the bridge, learned skills through the policy
runner's run_skill), with feedback per step (planning, executing i/n, failed, replanning) and
replanning from the scene as then perceived. It succeeds when every atom of the goal holds in
the scene as perceived at the end ((DoneBiOp insert): the cell's task success). A plan given
in the goal must be one this node answered to plan_task; it runs first, and replanning
follows from the current scene.

The switching conditions come from parameter `switching`: `demonstrations` (sampled from the
skill dataset of `svip segment`) or `learned` (the generators of `svip train`, each skill's
own: its skill folder's models/, or `models_dir` for a planner of one skill). Learned ones are
loaded in this process, or, with parameter `learned_models` `service`, asked of the graph's
learned services (get_switching_condition, check_feasibility; svip_planner.service_models):
one request per stream call, the same plans for the same seeds. The skills
planned with are parameter `skills` (default: planner_config's), found by the skill registry.
One request at a time: a request while another runs is answered with "busy". The node keeps
serving after a bad request or a failed plan.

Nodes that die mid-plan (svip_planner.ros_cell): a policy runner or monitor that stops answering
fails its step and the executive replans once the launcher has it back; a bridge that is lost,
or comes back in another episode, ends the execution with a result naming it (with the steps,
replans and planning time so far). SIGINT and SIGTERM end any wait at once. The executive's
held record is saved at each step's start and end into the node's state folder (`state_dir`,
else the launcher's SVIP_STATE_DIR), and an execution in the same episode (a restarted
planner's resent goal) goes on from it as far as the cell as now seen agrees
(svip.execution.held_record).
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
import traceback
from collections import OrderedDict
from dataclasses import replace
from pathlib import Path

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from svip.cell.cell_config import cell_config
from svip.cell.setups import setup_objects
from svip.commands.eval_svip import parse_region
from svip.config import config_dir
from svip.execution.executive import ExecutionResult, Executive, ExecutiveSettings, StepFailed
from svip.execution.held_record import HeldRecordFile, record_of, restore
from svip.execution.remote import RemoteSkill, summarize
from svip.files import FileError
from svip.launch.resources import return_freed_memory
from svip.launch.supervisor import STATE_DIR_ENV
from svip.perception.settings import load_perception_config
from svip.planning.assembly import PlannerSources, build_planner, planner_effects
from svip.planning.tamp import Plan, PlanResult, SViPPlanner
from svip.scene_graph.settings import fixture_regions, load_scene_graph_config
from svip_msgs.action import ExecutePlan
from svip_msgs.msg import Plan as PlanMsg
from svip_msgs.srv import PlanTask
from svip_planner.ros_cell import Cancelled, CellError, PeerLost, RosCell, RosCellSettings
from svip_planner.service_models import (
    LEARNED_MODELS,
    LearnedServiceError,
    ServiceModelSettings,
    service_model_set,
)
from svip_ros import conversions as conv
from svip_ros.cell_topics import episode_token
from svip_ros.liveness import announce_alive
from svip_ros.node import declare, guarded_service, run
from svip_ros.qos import LATCHED

CACHED_PLANS = 8


def project_path(path: str, base: Path) -> Path:
    p = Path(path)
    return p if p.is_absolute() else base / p


class ObservedPlanner:
    """The planner as the executive sees it, telling the node about each plan; the first plan
    may be given (a plan answered earlier by plan_task)."""

    def __init__(self, planner: SViPPlanner, on_plan, first: PlanResult | None = None) -> None:
        self._planner, self._on_plan, self._first = planner, on_plan, first
        self.current: Plan | None = None

    def plan(self, scene, goal=None, time_limit=None, seed: int = 0, done=frozenset()):
        self._on_plan(None)
        result, self._first = self._first, None
        if result is None:
            result = self._planner.plan(scene, goal, time_limit, seed=seed, done=done)
        self.current = result.plan
        self._on_plan(result)
        return result

    def __getattr__(self, name: str):
        return getattr(self._planner, name)


class ReportingExecutive(Executive):
    """The core executive, reporting the step it starts (index in the current plan); with
    `subgoal_timeout_s` > 0 a step has succeeded only once the scene graph monitor reports
    its observable effects (e.g. "(AtGrasp left socket)") within that many wall seconds."""

    def __init__(
        self, *args, on_step, subgoal_timeout_s: float = 0.0, record=None, **kwargs
    ) -> None:
        super().__init__(*args, **kwargs)
        self.on_step = on_step
        self.subgoal_timeout_s = subgoal_timeout_s
        # record(executive, picking): the held record written at each step's start (picking:
        # (arm, object) of a pick it starts) and end (svip.execution.held_record)
        self.record = record or (lambda _executive, _picking: None)

    def execute(self, step, seed: int) -> None:
        plan = self.planner.current
        steps = plan.steps if plan is not None else [step]
        index = next((i for i, s in enumerate(steps) if s is step), 0)
        self.on_step(index, len(steps), step)
        picking = (step.arm, step.arguments["?o"]) if step.action == "pick" else None
        self.record(self, picking)
        try:
            super().execute(step, seed)
        finally:
            self.record(self, None)  # verified and held, or failed
        if self.subgoal_timeout_s > 0:
            self.confirm(step)

    def confirm(self, step) -> None:
        atoms = summarize(step, self.planner.domain).subgoal
        if not atoms:
            return
        condition = atoms[0] if len(atoms) == 1 else f"(and {' '.join(atoms)})"
        try:
            held, message = self.cell.wait_subgoal(condition, self.subgoal_timeout_s)
        except PeerLost as exc:  # the step was done; the monitor that was to see it is back
            self.say(f"{exc}: asking the restarted monitor")
            held, message = self.cell.wait_subgoal(condition, self.subgoal_timeout_s)
        if not held:
            raise StepFailed(
                f"{step.label}: the scene graph monitor did not report {condition} within "
                f"{self.subgoal_timeout_s:.1f} s ({message})"
            )
        self.say(f"sub-goal {condition} reported by the monitor")


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__("planner")
        defaults = PlannerSources()
        switching = declare(self, "switching", defaults.switching, "learned or demonstrations")
        skills = [n for n in declare(self, "skills", [""], "[''] planner_config's skills") if n]
        models_dir = declare(self, "models_dir", "", "one skill's svip train folder; '': each's")
        dataset = declare(self, "dataset", "", "svip segment skill dataset; '': train.yaml's")
        planner_yaml = declare(self, "planner_config", "planner.yaml", "planner YAML (config/)")
        executive_yaml = declare(self, "executive_config", "executive.yaml", "executive YAML")
        self.default_timeout = float(declare(self, "plan_timeout_s", 0.0, "0: planner.yaml's"))
        self.max_timeout = float(declare(self, "max_plan_timeout_s", 600.0, "longest timeout"))
        self.subgoal_timeout_s = float(
            declare(self, "subgoal_timeout_s", 5.0, "wait for the monitor's report; 0: off")
        )
        skill_names = [
            n for n in declare(self, "skills_run_by_runner", [""], "'': all with effects") if n
        ]
        cell = cell_config()
        evidence = load_perception_config().evidence
        self.cell_settings = RosCellSettings(
            control_dt=cell.control_dt,
            camera_period_s=float(declare(self, "camera_period_s", 0.1, "camera frame period")),
            observe_timeout_s=float(declare(self, "observe_timeout_s", 20.0, "wait for a frame")),
            service_timeout_s=float(declare(self, "service_timeout_s", 20.0, "wait for a reply")),
            trajectory_timeout_s=float(declare(self, "trajectory_timeout_s", 60.0, "extra wait")),
            policy_timeout_scale=float(declare(self, "policy_timeout_scale", 1.0, "runner x")),
            effect_grace_s=float(declare(self, "effect_grace_s", 2.0, "effect report after")),
            hold_retry_s=float(declare(self, "hold_retry_s", 0.2, "refused hold made again")),
            min_points=int(declare(self, "min_points", 8, "points of a perceived object")),
            reset_settle_s=float(declare(self, "reset_settle_s", 0.5, "frames dropped after")),
            status_attempt_s=float(declare(self, "status_attempt_s", 3.0, "status sent again")),
            accept_timeout_s=float(declare(self, "accept_timeout_s", 5.0, "goal sent again")),
            peer_silence_s=float(declare(self, "peer_silence_s", 5.0, "no feedback: lost")),
            peer_return_s=float(declare(self, "peer_return_s", 30.0, "wait for a lost server")),
            skill_resumes=int(declare(self, "skill_resumes", 1, "goes on past a lost runner")),
            rejected_topic=str(
                declare(self, "rejected_topic", "sim_bridge/rejected", "the cell's refusals")
            ),
            velocity_limits=tuple(float(v) for v in cell.velocity_limits),
            # a trial's first observation fuses as many frames as the in-process cell's
            first_frames=evidence.first_frames,
            first_extra_frames=evidence.first_extra_frames,
        )
        self.task = declare(self, "task", "", "the cell task (tasks.yaml; '': the default)")
        import torch

        torch.set_num_threads(int(declare(self, "threads", 1, "torch threads")))
        self.velocity = cell.velocity_limits
        sources = PlannerSources(
            switching=switching,
            # the node's paths: models_dir under config/, dataset under the project root
            models_dir=project_path(models_dir, config_dir()) if models_dir else None,
            dataset=project_path(dataset, config_dir().parent) if dataset else None,
            planner_config=planner_yaml,
            skills=tuple(skills),
        )
        learned_models = declare(self, "learned_models", "in_process", "in_process or service")
        services = ServiceModelSettings(
            switching_service=declare(
                self, "switching_service", "get_switching_condition", "learned_models service"
            ),
            feasibility_service=declare(
                self, "feasibility_service", "check_feasibility", "learned_models service"
            ),
            timeout_s=self.cell_settings.service_timeout_s,
        )
        if learned_models not in LEARNED_MODELS:
            raise ValueError(
                f"learned_models must be one of {', '.join(LEARNED_MODELS)}, got {learned_models!r}"
            )
        self.learned_models = learned_models if switching == "learned" else "in_process"
        models = None  # the planner's own: loaded in this process
        if self.learned_models == "service":
            models = service_model_set(self, sources.skill_folders(), services)
        self.planner = build_planner(sources, models)
        regions = list(declare(self, "regions", [""], "named regions NAME:X,Y,HALF_X,HALF_Y"))
        fixtures = [f for f in declare(self, "fixtures", [""], "fixtures (the bin)") if f]
        # a task's fixtures (tasks.yaml, objects.yaml: the bin) are regions where the cell's
        # layout puts them, containers a goal's In asks about
        self.planner.regions = (
            *(parse_region(r) for r in regions if r),
            *fixture_regions(cell_config(), tuple(fixtures)),
        )
        self.exec_settings = ExecutiveSettings.load(executive_yaml)
        # the learned skills' observable effects: the executive needs one per skill it runs
        # (the policy runner asks the scene graph monitor for it; nothing asks the simulator)
        self.effects = planner_effects(self.planner)
        unknown = sorted(set(skill_names) - set(self.effects))
        if unknown:
            raise ValueError(
                f"skills_run_by_runner: no observable effect of {unknown} in the planner's "
                f"skill folders (have {sorted(self.effects)})"
            )
        self.policies = {
            name: RemoteSkill(name, effect.objects)
            for name, effect in self.effects.items()
            if not skill_names or name in skill_names
        }
        self.cell = RosCell(self, self.cell_settings, self.setup_objects)
        # the executive's held record, saved for the executive of a restarted planner
        # (svip.execution.held_record): a held object as perceived misleads the plan
        folder = declare(
            self, "state_dir", "", f"where the held record is saved ('': ${STATE_DIR_ENV})"
        ) or os.environ.get(STATE_DIR_ENV, "")
        self.held_file = HeldRecordFile(folder) if folder else None
        self.release_opening = load_scene_graph_config().grasp.open_off
        self.busy = threading.Lock()
        self.plans: OrderedDict[tuple[int, int], PlanResult] = OrderedDict()
        self.pub_plan = self.create_publisher(PlanMsg, "~/plan", LATCHED)
        group = ReentrantCallbackGroup()
        self.create_service(
            PlanTask, "plan_task", guarded_service(self, "plan_task")(self.on_plan_task),
            callback_group=group,
        )  # fmt: skip
        self.server = ActionServer(
            self,
            ExecutePlan,
            "execute_plan",
            execute_callback=self.execute,
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=group,
        )
        self.alive = announce_alive(self)  # serving: the console watches it (svip_ros.liveness)
        self.get_logger().info(
            f"planner ready: switching {switching} ({self.learned_models}), domain "
            f"{self.planner.domain.name}, "
            f"default goal {self.planner.config['goal']}"
        )

    # -- messages ---------------------------------------------------------------------------
    def plan_msg(self, plan: Plan, planning_time: float | None = None) -> PlanMsg:
        speed = self.exec_settings.speed
        steps = [
            conv.plan_step(summarize(s, self.planner.domain), self.velocity, speed)
            for s in plan.steps
        ]
        seconds = time.time()
        return conv.plan(plan.goal, steps, planning_time or plan.planning_time, seconds)

    def remember(self, msg: PlanMsg, result: PlanResult) -> None:
        self.plans[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = result
        while len(self.plans) > CACHED_PLANS:
            self.plans.popitem(last=False)

    def setup_objects(self, setup: str) -> tuple[str, ...]:
        """The objects the cell's setup places (setups of the task's file; none for a setup not
        there, e.g. the real cell's)."""
        try:
            return setup_objects(setup, self.task or None)
        except (ValueError, KeyError):
            return ()

    # -- plan_task --------------------------------------------------------------------------
    def on_plan_task(self, request: PlanTask.Request, response: PlanTask.Response):
        if not self.busy.acquire(blocking=False):
            response.success, response.message = False, "busy: another request is running"
            return response
        try:
            goal = request.goal.strip() or self.planner.config["goal"]
            timeout = float(request.timeout) or self.default_timeout or None
            if timeout is not None and not 0 < timeout <= self.max_timeout:
                # a service cannot be cancelled: a search of 1e308 s would hold the node for ever
                raise ValueError(
                    f"timeout must be in (0, {self.max_timeout:g}] s, got {request.timeout}"
                )
            scene, _ = self.cell.observe()
            self.planner.check_goal(goal, scene)
            result = self.planner.plan(scene, goal, timeout, seed=int(request.seed))
            if result.plan is None:
                response.success = False
                response.message = f"no plan: {result.reason} ({result.planning_time:.2f} s)"
                return response
            response.plan = self.plan_msg(result.plan)
            self.remember(response.plan, result)
            self.pub_plan.publish(response.plan)
            response.success = True
            response.message = (
                f"{len(result.plan)} steps in {result.planning_time:.2f} s: "
                f"{' '.join(result.plan.skeleton())}"
            )
            return response
        except CellError as exc:
            response.success, response.message = False, f"cell: {exc}"
            return response
        except LearnedServiceError as exc:
            response.success, response.message = False, f"learned services: {exc}"
            return response
        finally:
            self.busy.release()
            return_freed_memory()

    # -- execute_plan -----------------------------------------------------------------------
    def execute(self, goal_handle) -> ExecutePlan.Result:
        if not self.busy.acquire(blocking=False):
            goal_handle.abort()
            return ExecutePlan.Result(success=False, message="busy: another request is running")
        try:
            return self._execute(goal_handle)
        except (ValueError, CellError, LearnedServiceError) as exc:
            self.get_logger().warning(f"execute_plan: {exc}")
            with contextlib.suppress(Exception):  # a node shutting down cannot send it
                if goal_handle.is_cancel_requested:
                    goal_handle.canceled()
                else:
                    goal_handle.abort()
            return ExecutePlan.Result(success=False, message=str(exc))
        except Exception as exc:  # a bug must not take the node down
            self.get_logger().error(f"execute_plan: internal error:\n{traceback.format_exc()}")
            goal_handle.abort()
            return ExecutePlan.Result(success=False, message=f"internal error: {exc!r}")
        finally:
            self.cell.cancelled = lambda: False
            self.busy.release()
            return_freed_memory()

    def _execute(self, goal_handle) -> ExecutePlan.Result:
        request = goal_handle.request
        first = None
        if request.plan.steps:
            key = (request.plan.header.stamp.sec, request.plan.header.stamp.nanosec)
            first = self.plans.get(key)
            if first is None:
                raise ValueError("the given plan was not made by this planner (plan_task); "
                                 "send a goal instead")  # fmt: skip
        goal = request.goal.strip() or (first.plan.goal if first else self.planner.config["goal"])
        self.cell.cancelled = lambda: goal_handle.is_cancel_requested
        scene, _ = self.cell.observe()
        self.planner.check_goal(goal, scene)
        feedback = Feedback(goal_handle)
        settings = self.exec_settings
        if request.max_replans:
            settings = replace(settings, max_replans=int(request.max_replans))
        planner = ObservedPlanner(self.planner, feedback.on_plan, first)
        executive = ReportingExecutive(
            planner,
            self.cell,
            self.policies,
            settings,
            on_event=feedback.on_event,
            on_step=feedback.on_step,
            subgoal_timeout_s=self.subgoal_timeout_s,
            effects=self.effects,
            record=self._write_record,
        )
        self._restore_record(executive, scene)
        # what was done so far stays in `result` when the graph ends the run (a lost bridge)
        result = ExecutionResult(False, "")
        self.cell.hold_episode()
        try:
            executive.run(goal, seed=int(request.seed), result=result)
        except CellError as exc:
            if isinstance(exc, Cancelled) and not self.context.ok():
                raise  # shutting down: nothing will carry a result
            result.success, result.message = False, str(exc)
            self.get_logger().warning(f"execute_plan: {exc}")
        finally:
            self.cell.hold_episode(False)
        return self._finish(goal_handle, result, feedback)

    # -- the executive's held record across a restart (svip.execution.held_record) -----------
    def _episode(self) -> str:
        with self.cell.lock:
            return episode_token(self.cell.episode[4])[0] if self.cell.episode else ""

    def _restore_record(self, executive: Executive, scene) -> None:
        """A new execution goes on from the held record of this episode's last one (the
        executive of a planner that died mid-plan, or of an earlier goal), as far as the cell
        as now seen (`scene`) agrees."""
        if self.held_file is None:
            return
        log = self.get_logger()
        try:
            saved = self.held_file.read()
        except FileError as exc:
            log.warning(f"the saved held record is not restored: {exc}")
            return
        episode = self._episode()
        if saved is None or not episode:
            return
        if saved.episode != episode:
            log.info(
                f"not restoring the saved held record ({self.held_file.path}): it is of "
                f"episode {saved.episode[:8]}, the cell runs {episode[:8]}"
            )
            return
        said = restore(executive, saved, scene, self.release_opening)
        text = "; ".join(said) or "nothing held"
        log.info(f"restored the held record of episode {episode[:8]}: {text}")
        executive.say(f"held record restored: {text}")

    def _write_record(self, executive: Executive, picking) -> None:
        episode = self._episode()
        if self.held_file is None or not episode:
            return
        try:
            self.held_file.write(record_of(executive, episode, picking))
        except OSError as exc:  # the execution goes on; a restart would find the last record
            self.get_logger().error(f"the held record could not be saved: {exc}")

    def _finish(self, goal_handle, result: ExecutionResult, feedback) -> ExecutePlan.Result:
        out = ExecutePlan.Result(
            success=bool(result.success),
            message=result.message,
            steps_executed=int(result.steps_executed),
            replans=int(result.replans),
            planning_time=float(result.planning_time),
        )
        if result.plans:
            out.executed_plan = self.plan_msg(result.plans[-1])
        feedback.send("succeeded" if result.success else "failed", result.message)
        self.get_logger().info(
            f"execute_plan: {'succeeded' if result.success else 'failed'}: {result.message} "
            f"({result.steps_executed} steps, {result.replans} replans, "
            f"planning {result.planning_time:.2f} s)"
        )
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif result.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return out

    def destroy_node(self) -> None:
        self.cell.inputs.close()
        super().destroy_node()


class Feedback:
    """ExecutePlan feedback from the executive's plans, steps and events."""

    def __init__(self, goal_handle) -> None:
        self.goal_handle = goal_handle
        self.index, self.count, self.action = 0, 0, ""

    def send(self, status: str, message: str = "") -> None:
        self.goal_handle.publish_feedback(
            ExecutePlan.Feedback(
                step_index=self.index,
                step_count=self.count,
                step_action=self.action,
                status=status,
                message=message,
            )
        )

    def on_plan(self, result: PlanResult | None) -> None:
        if result is None:
            self.send("planning")
        elif result.plan is not None:
            self.index, self.count, self.action = 0, len(result.plan), ""
            self.send("planning", f"plan: {' '.join(result.plan.skeleton())}")

    def on_step(self, index: int, count: int, step) -> None:
        self.index, self.count, self.action = index, count, step.label
        self.send("executing", step.label)

    def on_event(self, text: str) -> None:
        if text.startswith("step failed") or text.startswith("the plan ran"):
            # a step, or the goal not seen at the plan's end: why the plan is made again
            self.send("failed", text)
        elif text.startswith("replanning"):
            self.send("replanning", text)
        elif text.startswith("policy"):
            self.send("waiting", text)
        elif text.startswith("sub-goal"):
            self.send("confirmed", text)


def main() -> int:
    return run(PlannerNode, threads=4)


if __name__ == "__main__":
    raise SystemExit(main())
