"""The executive: plan from the current scene, run each step (a motion primitive's trajectory,
or a learned skill's policy), check what the step should have achieved, and replan from the
scene as perceived when a step fails, within a bounded number of attempts.

Everything it decides comes from joints and perception: a learned skill is done when its
observable effect (svip.skills.effects, written by `svip segment`) is seen, and the goal is
reached when it holds in the scene as perceived, with (DoneBiOp a) for the skills whose effect
was seen. The simulator's success is the evaluation referee's alone.

Every motion is re-planned by OMPL from the measured joints and the freshly perceived objects
just before it runs (the planner's streams checked it against the scene at planning time).

The streams check one arm's motions against the other arm where it stood when the plan was
made; a plan may move the other arm first (over the spot where an object is to be handed over
through the table). A motion that is blocked there, and would not be with the other arm at its
start pose, first moves the other arm out of the way; that arm is brought back to where the
plan has it before its own next pick, place or learned skill.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from svip.action_layout import ARM_JOINTS, ARMS, GRIPPER
from svip.cell.cell_config import cell_config
from svip.cell.kinematics import Pose, gripper_poses
from svip.collision import CollisionWorld
from svip.config import config_loader, load_yaml
from svip.execution.cell import CellInterface, PolicyStepper
from svip.execution.held import HeldObject, HeldObjects
from svip.planning.motion import MotionPlanner, MotionResult
from svip.planning.scene import PerceivedObject, PlanningScene, pose_matrix
from svip.planning.tamp import LEARNED_SKILL, Plan, PlanStep, SViPPlanner
from svip.primitives import (
    PrimitiveError,
    axis_approach_path,
    back_off_trajectory,
    joined_carry,
    joined_timing,
    level_turn_poses,
    pick_trajectory,
    place_trajectory,
    timed,
)
from svip.skills.pddl import UnknownObjectError, conjunction, parse_sexpr

if TYPE_CHECKING:
    from svip.scene_graph.settings import Region
    from svip.skills.effects import SkillEffect

OTHER = {"left": "right", "right": "left"}


class StepFailed(RuntimeError):
    """A plan step could not be run, or did not achieve what it should have."""


class MotionFailed(StepFailed):
    """No motion was found for an arm; `result` says why (a start in collision, no time)."""

    def __init__(self, arm: str, result: MotionResult):
        super().__init__(f"{arm}: no motion to the target ({result.reason})")
        self.result = result


@dataclass(frozen=True)
class ExecutiveSettings:
    max_replans: int
    speed: float
    holding_speed: float
    lift_height: float
    release_retreat: float
    release_settle_s: float
    drop_tip: float  # rad: a drop from fingers that close vertically turns them this far open
    grasp_min_opening: float
    policy_timeout_s: float
    motion_time_limit: float
    motion_retry_time_limit: float  # a motion not found in motion_time_limit: once more, this long
    carry_max_tilt: float
    endpoint_slack: float
    make_way: bool
    at_conf_tolerance: float
    command_lag_tolerance: float
    place_tolerance: float
    held_agreement: float
    plan_drift: float  # an object to be picked seen this far (xy) from where the plan has it
    agenda_min_literals: int  # a goal of this many placements or more is planned by agenda
    home_empty_arms: bool  # after a failed step the arms that hold nothing go to start first
    # An empty arm returning into a learned skill's start comes in this far straight along
    # its gripper's axis (`_enter_along_axis`); 0: by the motion planner alone
    skill_approach: float = 0.0

    @classmethod
    @config_loader
    def load(cls, name: str = "executive.yaml") -> ExecutiveSettings:
        raw = load_yaml(name)
        return cls(
            max_replans=int(raw["max_replans"]),
            speed=float(raw["speed"]),
            holding_speed=float(raw["holding_speed"]),
            lift_height=float(raw["lift_height_m"]),
            release_retreat=float(raw["release_retreat_m"]),
            release_settle_s=float(raw["release_settle_s"]),
            drop_tip=math.radians(float(raw["drop_tip_deg"])),
            grasp_min_opening=float(raw["grasp_min_opening"]),
            policy_timeout_s=float(raw["policy_timeout_s"]),
            motion_time_limit=float(raw["motion_time_limit_s"]),
            motion_retry_time_limit=float(raw["motion_retry_time_limit_s"]),
            carry_max_tilt=math.radians(float(raw["carry_max_tilt_deg"])),
            endpoint_slack=float(raw["motion_endpoint_slack_rad"]),
            make_way=bool(raw["make_way"]),
            at_conf_tolerance=float(raw["at_conf_tolerance_rad"]),
            command_lag_tolerance=float(raw["command_lag_tolerance_rad"]),
            place_tolerance=float(raw["place_tolerance_m"]),
            held_agreement=float(raw["held_agreement_m"]),
            plan_drift=float(raw["plan_drift_m"]),
            agenda_min_literals=int(raw["agenda_min_literals"]),
            home_empty_arms=bool(raw["home_empty_arms"]),
            skill_approach=float(raw["skill_approach_m"]),
        )


# The steps that start from wherever their arm is (no return to where the plan has it first)
FROM_ANYWHERE = ("transit", "transfer", "place-level")

# The predicates of a placement goal's literals (an object on a region, in a container).
PLACEMENTS = ("On", "In")


def goal_agenda(goal: str, min_literals: int) -> tuple[str, ...] | None:
    """The literals of a goal planned one at a time, in the goal's order: a conjunction of
    `min_literals` or more placements (On, In) of different objects (Table-to-Bin's cubes in the
    bin); None for any other goal (planned whole). Each placement is planned from the scene
    as then seen, with those before it kept: the search grows with the objects a plan moves,
    and a goal of independent placements needs none of them planned together."""
    literals = conjunction(parse_sexpr(goal), "goal")
    placements = [
        lit for lit in literals if lit.positive and lit.atom[0] in PLACEMENTS and len(lit.atom) == 3
    ]
    objects = {lit.atom[2] if lit.atom[0] == "In" else lit.atom[1] for lit in placements}
    if len(literals) < max(min_literals, 2) or len(placements) < len(literals):
        return None
    if len(objects) < len(placements):
        return None
    return tuple(f"({' '.join(lit.atom)})" for lit in literals)


def rest_untouched(
    scene: PlanningScene,
    resting: dict[str, PerceivedObject],
    touched: set[str],
    rise_m: float = 0.03,
) -> tuple[PlanningScene, list[str]]:
    """An object that no pick or skill has moved (not in `touched`, or put down since) rests
    where it was last seen resting: seen in the air, its last resting view stands. In the air
    is its floor more than `rise_m` above the resting view's, or all of its visible points more
    than `rise_m` above the resting view's top (an arm hovering over it hides it, and its mask
    bled onto the arm: a socket seen 25 cm up, at the taker's gripper, made every motion start
    in collision; a cube seen only on the arm above it, 20-31 cm up, which perception stood on
    the table as a 31 cm pillar, floor on the table, blocked the handoff's taker).
    `resting` is updated with the objects seen resting now. Returns the scene and the objects
    whose resting view stood in."""
    objects, floating = dict(scene.objects), []
    for name, seen in scene.objects.items():
        if name in touched:
            continue
        if seen.resting:
            resting[name] = seen
        elif name in resting and (
            seen.floor() - resting[name].floor() > rise_m
            or float(seen.cloud[:, 2].min()) - resting[name].top > rise_m
        ):
            objects[name] = resting[name]
            floating.append(name)
    return replace(scene, objects=objects), floating


def rest_covered(
    scene: PlanningScene,
    resting: dict[str, PerceivedObject],
    touched: set[str],
    containers: Sequence[Region],
) -> tuple[PlanningScene, list[str]]:
    """An object that no pick or skill has moved since it was last seen resting inside a
    container (a bin), and that is not seen now, is there still: the objects dropped in after
    it cover it from the camera above (the first of eight cubes, under the next four, was
    "unknown" and its placement "can never hold"). Returns the scene and the objects so kept."""
    objects, covered = dict(scene.objects), []
    for name, seen in resting.items():
        if name in objects or name in touched:
            continue
        if any(region.contains_xy(seen.centre) for region in containers):
            objects[name] = seen
            covered.append(name)
    return replace(scene, objects=objects), covered


def outside_footprint(seen: PerceivedObject, pose: np.ndarray, margin_m: float = 0.01) -> float:
    """The fraction of `seen`'s points (xy) outside the object's footprint (its declared
    shape's, objects.yaml; a fragment's fitted box is shorter) placed at `pose` (x, y, z, yaw),
    grown by `margin_m`."""
    if not len(seen.cloud):
        return 0.0
    T = pose_matrix(pose)
    local = (seen.cloud - T[:3, 3]) @ T[:3, :3]  # world -> the pose's frame
    footprint = cell_config().objects[seen.name].shape.footprint_half
    half = np.asarray(footprint, dtype=np.float64) + margin_m
    inside = np.all(np.abs(local[:, :2]) <= half, axis=1)
    return 1.0 - float(np.mean(inside))


def declared_half_height(name: str) -> float:
    """Half the height of the object's declared shape (objects.yaml)."""
    return float(cell_config().objects[name].shape.half_height)


def lifted(before, after, rise_m: float, height_m: float) -> bool:
    """Whether a pick lifted an object seen `before` (None: not seen) and `after` it: the
    median height of its points rose by rise_m. Not its lowest point (`resting`): a mask that
    bled onto the table below a lifted object gives it a few points at the table (a socket
    lifted 10 cm read as resting). The rise is counted from the median before, but from no
    higher than the top of the object of `height_m` (its declared height) standing where it
    was seen (its floor): a view with the arm over the object has its mask bled onto the arm,
    its median at the fingers, and a socket lifted 8 cm in the fingers was then judged "still
    on the table after the lift" (xy-ood 730005's pick; 730015's pick again after a put-down,
    when no untouched resting view is left to take `before` from)."""
    if before is None:
        return not after.resting
    start = min(float(np.median(before.cloud[:, 2])), before.floor() + height_m)
    return float(np.median(after.cloud[:, 2])) - start >= rise_m


@dataclass
class ExecutionResult:
    success: bool
    message: str
    plans: list[Plan] = field(default_factory=list)
    steps_executed: int = 0
    replans: int = 0
    planning_time: float = 0.0

    @property
    def sequence_length(self) -> int:
        """Actions executed (the metric of Table II)."""
        return self.steps_executed


class Executive:
    """Runs a goal (`run`): plans, executes each step, replans. A learned skill's step runs the
    policy and watches the effect of the skill the step names (`policies`, `effects`: skill
    name -> its policy, its observable effect; a lazy mapping loads a policy when asked)."""

    def __init__(
        self,
        planner: SViPPlanner,
        cell: CellInterface,
        policies: Mapping[str, PolicyStepper],
        settings: ExecutiveSettings | None = None,
        on_event: Callable[[str], None] | None = None,
        effects: Mapping[str, SkillEffect] | None = None,
    ) -> None:
        self.planner = planner
        self.cell = cell
        self.policies = policies
        if effects is None:  # the skills the planner plans with: its skill folders'
            from svip.skills.effects import load_effects

            effects = load_effects([s.path for s in planner.skills])
        self.effects = dict(effects)  # PDDL skill name -> its observable effect
        self.done: set[str] = set()  # skills whose effect was observed (DoneBiOp)
        self.settings = settings or ExecutiveSettings.load()
        # what the arms hold by the executive's own account (its verified picks)
        self.holding = HeldObjects(self.settings.held_agreement, self.settings.grasp_min_opening)
        self.say = on_event or (lambda _text: None)
        self.velocity = None
        self.heights: dict[str, float] = {}  # objects' heights, seen while they rested
        # arms moved out of the other's way: where the plan had them (6 joints)
        self.displaced: dict[str, np.ndarray] = {}
        self.unchecked: dict[str, np.ndarray] = {}  # placed, not seen since: where they should be
        # objects a place-level of the current plan set down: the pose it planned, and the
        # object as then seen with the arm out of the view (_pick takes it there)
        self.set_down: dict[str, tuple[np.ndarray, PerceivedObject]] = {}
        # objects as last seen resting, and those a pick or skill has moved and no place has
        # put down since: nothing lifts the others, so seen in the air they are seen through
        # what is nearer (see `_untouched`)
        self.resting: dict[str, PerceivedObject] = {}
        self.touched: set[str] = set()
        self.covered: set[str] = set()  # unseen, kept where they rest in a container
        self.containers = tuple(r for r in planner.all_regions() if r.container)

    def observe(self) -> PlanningScene:
        """The scene now, held objects where their grasps put them (svip.execution.held);
        lifted objects get the heights they were seen with on the table."""
        scene, _ = self.cell.observe()
        scene = self.holding.apply(scene, self.say)
        scene = self._untouched(scene)
        self.heights.update(scene.heights())
        return scene.with_heights(self.heights)

    def _untouched(self, scene: PlanningScene) -> PlanningScene:
        scene, floating = rest_untouched(scene, self.resting, self.touched)
        for name in floating:
            self.say(f"{name} seen in the air, untouched: as it rested")
        scene, covered = rest_covered(scene, self.resting, self.touched, self.containers)
        for name in covered:
            if name not in self.covered:
                self.say(f"{name} not seen: covered in its container, where it was last seen")
        self.covered = set(covered)
        return scene

    # -- the loop ---------------------------------------------------------------------------
    def run(
        self,
        goal: str | None = None,
        seed: int = 0,
        time_limit: float | None = None,
        result: ExecutionResult | None = None,
    ) -> ExecutionResult:
        """Plan, execute, replan on failure (max_replans times, per placement of a goal
        planned by agenda); `time_limit` bounds the planning of all attempts together
        (default: the planner's time_limit_s). The outcome is written into `result`
        as the run goes (a caller that stops the run midway still has what was done)."""
        result = result if result is not None else ExecutionResult(False, "")
        goal = goal or self.planner.config["goal"]
        budget = float(time_limit or self.planner.config["time_limit_s"])
        agenda = goal_agenda(goal, self.settings.agenda_min_literals)
        attempt = failures = 0
        while failures <= self.settings.max_replans:
            self.displaced.clear()  # a new plan starts from where the arms are
            self.unchecked.clear()
            self.set_down.clear()
            scene = self._look_for_hidden(self.observe())
            target = goal if agenda is None else self._agenda_target(goal, agenda, scene)
            left = budget - result.planning_time
            if left <= 0:
                result.message = f"planning time of {budget:.0f} s used up"
                return result
            if agenda is not None:  # one placement's plan within the planner's own limit
                left = min(left, float(self.planner.config["time_limit_s"]))
            try:
                planned = self.planner.plan(
                    scene, target, left, seed=seed + 1000 * attempt, done=self.done
                )
                attempt += 1
            except UnknownObjectError as exc:  # e.g. knocked off the table: nothing to plan on
                result.message = f"planning failed: {exc} in the scene as now perceived"
                self.say(result.message)
                return result
            result.planning_time += planned.planning_time
            if planned.plan is None:
                result.message = f"planning failed: {planned.reason}"
                self.say(result.message)
                return result
            plan = planned.plan
            result.plans.append(plan)
            self.say(f"plan ({planned.planning_time:.2f} s): {' '.join(plan.skeleton())}")
            try:
                for index, step in enumerate(plan.steps):
                    self._check_plan_poses(plan, index)
                    self.say(f"executing {step.label}")
                    self.execute(step, seed)
                    result.steps_executed += 1
            except StepFailed as exc:
                self.say(f"step failed: {exc}")
                result.message = str(exc)
                failures += 1
                if failures <= self.settings.max_replans:
                    result.replans += 1
                    self.say("replanning from the current scene")
                    self._clear_empty_arms()
                continue
            if self.goal_holds(goal):
                result.success, result.message = True, "goal reached"
                return result
            if target != goal and self.goal_holds(target):
                # the agenda's next placement: a new plan, not a replan, and max_replans
                # counts again for it (the planning time and the episode limit bound the run)
                failures = 0
                self._clear_empty_arms()
                continue
            result.message = f"the plan ran, but {target} is not seen to hold"
            if unseen := self._unseen(target):
                result.message += f" (not seen: {' '.join(unseen)})"
            self.say(result.message)
            failures += 1
            if failures <= self.settings.max_replans:
                result.replans += 1
                self.say("replanning from the current scene")
        result.message = f"gave up after {result.replans} replans: {result.message}"
        return result

    def _agenda_target(self, goal: str, agenda: tuple[str, ...], scene: PlanningScene) -> str:
        """The agenda's placements up to the first one not seen to hold in `scene` (those
        before it must keep holding); the whole goal once all are seen to."""
        for k, literal in enumerate(agenda):
            if not self.planner.goal_holds(literal, scene, self.done.__contains__):
                target = agenda[: k + 1]
                self.say(f"agenda: {literal} ({k + 1} of {len(agenda)})")
                return target[0] if len(target) == 1 else f"(and {' '.join(target)})"
        return goal

    def _unseen(self, goal: str) -> list[str]:
        """The literals of `goal` not seen to hold now (what a plan's end left undone)."""
        scene = self.observe()
        unseen = []
        for lit in conjunction(parse_sexpr(goal), "goal"):
            text = f"({' '.join(lit.atom)})"
            text = text if lit.positive else f"(not {text})"
            if not self.planner.goal_holds(text, scene, self.done.__contains__):
                unseen.append(text)
        return unseen

    def goal_holds(self, goal: str) -> bool:
        """The goal in the scene as perceived now, (DoneBiOp a) for skills seen done."""
        return self.planner.goal_holds(goal, self.observe(), lambda skill: skill in self.done)

    def _clear_empty_arms(self) -> None:
        """After a failed step, and before the next placement of an agenda, each arm that
        holds nothing goes to its start pose, gripper open: a failed handoff left the taker's
        gripper closed on nothing beside the giver, and the planner's motions, which start from
        where the arms are, found no path from there (60 s of planning without a plan); the
        second cube's plan from the arms where the first one's ended (the taker over the bin,
        the giver at the handover) ran out of its 60 s in 2 of 10 trials (block 300000). The
        executive's own motion leaves a start in contact (motion_endpoint_slack_rad); one whose
        start is deeper in contact (the taker's fingers at the giver's) first backs off along
        its gripper's axis (release_retreat_m). An arm that cannot move tries again once the
        other has moved (it may have been the contact); one that still cannot stays."""
        if not self.settings.home_empty_arms:
            return
        start = np.asarray(cell_config().start_arm, dtype=np.float64)
        waiting = list(ARMS)
        for _ in range(2):
            scene = self.observe()
            held = self._held(scene)
            waiting = [
                arm
                for arm in waiting
                if arm not in held and not self._at(scene.q[ARM_JOINTS[arm]], start)
            ]
            stuck = [arm for arm in waiting if not self._go_home(arm, start)]
            if len(stuck) == len(waiting):
                break
            waiting = stuck
        for arm in waiting:
            self.say(f"{arm} stays where it is")

    def _at(self, q_arm: np.ndarray, q: np.ndarray) -> bool:
        """An arm's joints are at `q` when no joint is `at_conf_tolerance` or more off."""
        return bool(np.max(np.abs(q_arm - q)) < self.settings.at_conf_tolerance)

    def _go_home(self, arm: str, start: np.ndarray) -> bool:
        """`arm` (holding nothing) to `start`, backing off first from a start in collision."""
        self.say(f"the {arm} arm, empty, goes to its start pose")
        try:
            self._move(arm, start, {}, *self._grip(False), make_way=False)
            return True
        except StepFailed as exc:
            if not (isinstance(exc, MotionFailed) and exc.result.start_blocked):
                self.say(f"{arm}: {exc}")
                return False
        try:
            q_arm = self.cell.joint_positions()[ARM_JOINTS[arm]]
            self.say(f"the {arm} gripper backs off out of the contact")
            self._run(
                arm,
                back_off_trajectory(
                    arm, q_arm, self._velocity(), self.settings.release_retreat,
                    self.settings.speed,
                ),
            )  # fmt: skip
            self._move(arm, start, {}, *self._grip(False), make_way=False)
            return True
        except (StepFailed, PrimitiveError) as exc:
            self.say(f"{arm}: {exc}")
            return False

    def _look_for_hidden(self, scene: PlanningScene) -> PlanningScene:
        """Objects seen before that are not seen now (under an arm that a failed skill left
        over one: the plan would have no object to pick) are looked for again after each arm
        in turn, empty ones first, moves to its start pose, out of the top camera's view."""
        missing = sorted(set(self.heights) - set(scene.objects))
        if not missing:
            return scene
        start = np.asarray(cell_config().start_arm, dtype=np.float64)
        held = self._held(scene)
        for arm in sorted(ARMS, key=lambda a: a in held):
            if self._at(scene.q[ARM_JOINTS[arm]], start):
                continue
            self.say(f"{', '.join(missing)} not seen: the {arm} arm moves out of the view")
            try:
                self._move(arm, start, {}, *self._grip(arm in held), make_way=False)
            except StepFailed as exc:
                self.say(f"{arm} stays ({exc})")
                continue
            scene = self.observe()
            missing = sorted(set(self.heights) - set(scene.objects))
            if not missing:
                break
        return scene

    # -- steps ------------------------------------------------------------------------------
    def execute(self, step: PlanStep, seed: int) -> None:
        self._return_displaced(step)
        self._run_step(step, seed)
        self._check_unchecked()

    def _run_step(self, step: PlanStep, seed: int) -> None:
        if step.kind == LEARNED_SKILL:
            self._learned(step, seed)
            return
        handler = {
            "transit": self._transit,
            "transfer": self._transfer,
            "pick": self._pick,
            "place": self._place,
            "drop": self._place,
            "place-level": self._place_level,
            "place-joined": self._place_joined,
        }.get(step.action)
        if handler is None:
            raise StepFailed(f"no executor for action '{step.action}'")
        handler(step)

    def _velocity(self) -> np.ndarray:
        from svip.cell.cell_config import cell_config

        return np.asarray(cell_config().velocity_limits)

    def _world(self, scene: PlanningScene, held: dict[str, str]) -> CollisionWorld:
        from svip.cell.scene import build_model

        world = CollisionWorld(build_model(), padding=self.planner.settings.collision_padding)
        for name, obj in scene.objects.items():
            world.set_obstacle(name, obj.shape())
        for arm, name in held.items():
            if name in world.obstacles:
                world.attach(arm, name, scene.q)
        return world

    def _move(
        self,
        arm: str,
        goal_joints: np.ndarray,
        held: dict[str, str],
        gripper: float,
        speed: float | None = None,
        make_way: bool = True,
        held_contact_goal: bool = False,
    ):
        """Plan `arm`'s motion from the measured scene and run it; when it is blocked and would
        not be with the other arm at its start pose, move the other arm there first."""
        # an arm held back by a contact lags its command: a motion from where it is would
        # start with a jump the cell refuses, so the command is first brought onto the arm
        self._hold()
        scene = self.observe()
        result = self._plan_motion(
            arm, goal_joints, held, gripper, scene, held_contact_goal=held_contact_goal
        )
        if not result.success and make_way and self._make_way(arm, goal_joints, held, gripper):
            result = self._plan_motion(arm, goal_joints, held, gripper, self.observe())
        if not result.success and result.timed_out:
            result = self._plan_motion(
                arm, goal_joints, held, gripper, self.observe(),
                held_contact_goal=held_contact_goal,
                time_limit=self.settings.motion_retry_time_limit,
            )  # fmt: skip
        if not result.success:
            raise MotionFailed(arm, result)
        self._run(arm, timed(result.path, gripper, self._velocity(), speed or self.settings.speed))

    def _plan_motion(
        self,
        arm: str,
        goal_joints: np.ndarray,
        held: dict[str, str],
        gripper: float,
        scene: PlanningScene,
        q: np.ndarray | None = None,
        held_contact_goal: bool = False,
        time_limit: float | None = None,
    ):
        """OMPL from the arms at q (default: as measured in `scene`) to `goal_joints`
        (`held_contact_goal`: see MotionPlanner.plan), within `time_limit` (default: the
        settings' motion_time_limit)."""
        held = {**self._held(scene), **held}
        q = (scene.q if q is None else q).copy()
        goal = q.copy()
        goal[ARM_JOINTS[arm]] = goal_joints
        q[GRIPPER[arm]] = goal[GRIPPER[arm]] = gripper
        planner = MotionPlanner(self._world(scene, held))
        return planner.plan(
            arm,
            q,
            goal,
            ignore=("table",) if held else (),
            time_limit=time_limit or self.settings.motion_time_limit,
            endpoint_slack=self.settings.endpoint_slack,
            max_held_tilt=self.settings.carry_max_tilt,
            held_contact_goal=held_contact_goal,
        )

    def _make_way(
        self, arm: str, goal_joints: np.ndarray, held: dict[str, str], gripper: float
    ) -> bool:
        """Move the other arm to its start pose if that clears `arm`'s motion (remembering
        where it was, to bring it back before its next step). False when it would not help."""
        if not self.settings.make_way:
            return False
        other = OTHER[arm]
        scene = self.observe()
        here = scene.q[ARM_JOINTS[other]].copy()
        retreat = np.asarray(cell_config().start_arm, dtype=np.float64)
        if self._at(here, retreat):
            return False
        q = scene.q.copy()
        q[ARM_JOINTS[other]] = retreat
        if not self._plan_motion(arm, goal_joints, held, gripper, scene, q).success:
            return False
        holding = other in self._held(scene)
        self.say(f"{other} moves out of the {arm} arm's way")
        try:
            self._move(other, retreat, {}, *self._grip(holding), make_way=False)
        except StepFailed:
            return False
        self.displaced.setdefault(other, here)
        return True

    def _grip(self, holding: bool) -> tuple[float, float]:
        """(gripper command, speed) of an arm moving with or without an object."""
        return (0.0, self.settings.holding_speed) if holding else (1.0, self.settings.speed)

    def _return_displaced(self, step: PlanStep) -> None:
        """Bring arms moved out of the way back to where the plan has them before a step that
        starts there: a pick or place (its arm at ?q), a learned skill (both arms). A transit
        or transfer is planned from wherever its arm is, and a place-level turns the object
        level from wherever it is held."""
        if not self.displaced:
            return
        if step.kind == LEARNED_SKILL:
            arms = list(self.displaced)
        elif step.action == "place-joined":  # carried from where both arms hold the pair
            self.displaced.clear()
            return
        elif step.arm in self.displaced and step.action in FROM_ANYWHERE:
            self.displaced.pop(step.arm)
            return
        else:
            arms = [step.arm] if step.arm in self.displaced else []
        held = self._held(self.observe())
        for arm in arms:
            target = self.displaced.pop(arm)
            if step.kind != LEARNED_SKILL and "?q" in step.values:
                target = np.asarray(step.values["?q"], dtype=np.float64)
            self.say(f"{arm} returns to where the plan has it")
            # A learned skill starts with both arms at its switching condition: the other arm
            # is there already (a transfer took it) and must not be moved out of the way; a
            # return that cannot be made past it fails the step, and the executive replans.
            # (One that moved the handoff's giver, cube in hand, back to its start pose had
            # the policy start 19 cm from the taker.)
            # Its demonstrated start may have what one arm holds inside the other's open
            # fingers (the handoff's cube at the taker): that contact ends the return.
            learned = step.kind == LEARNED_SKILL
            if learned and arm not in held and self._enter_along_axis(arm, target):
                continue
            self._move(
                arm, target, {}, *self._grip(arm in held),
                make_way=not learned, held_contact_goal=learned,
            )  # fmt: skip

    def _enter_along_axis(self, arm: str, target: np.ndarray) -> bool:
        """Bring the empty `arm` to a learned skill's start `target` by a planned motion to the
        pose skill_approach back along its gripper's axis, then straight along the axis into
        it, as the demonstrations' taker comes in around the cube the giver holds. A planned
        motion into the start ends in whatever direction its last free configuration lies:
        it swept the taker's finger into the held cube, which then sat 1.8-2.5 cm off in the
        giver's fingers, and the handover missed it and dropped it (docs/decisions.md, "A taker
        comes into a handoff along its axis"). False, nothing moved, when the backed-off pose
        has no IK or no motion reaches it: the return is then planned as before."""
        if self.settings.skill_approach <= 0:
            return False
        try:
            path = axis_approach_path(arm, target, self.settings.skill_approach)
            self._move(arm, path[0], {}, *self._grip(False), make_way=False)
        except (PrimitiveError, StepFailed):
            return False
        self._run(arm, timed(path, 1.0, self._velocity(), self.settings.speed))
        return True

    def _hold(self) -> None:
        """Bring the cell's command onto the arms (an arm held back by a contact lags it); a
        hold the cell refuses fails the step like any refused trajectory (it had escaped as a
        ValueError and ended the trial), and the executive replans."""
        try:
            self.cell.hold(tolerance=self.settings.command_lag_tolerance)
        except ValueError as exc:
            raise StepFailed(f"command hold refused ({exc})") from exc

    def _run(self, arm: str, trajectory) -> None:
        """Run a trajectory; one the cell refuses (too fast from where the arm is commanded,
        outside the joint ranges) fails the step."""
        try:
            self.cell.run_trajectory(arm, trajectory)
        except ValueError as exc:
            raise StepFailed(f"{arm}: trajectory refused ({exc})") from exc

    @staticmethod
    def _held(scene: PlanningScene) -> dict[str, str]:
        """Objects in a gripper now (from the scene graph): they move with it."""
        graph = scene.scene_graph()
        return {e.parent: e.child for e in graph.edges if e.predicate == "AtGrasp"}

    def _transit(self, step: PlanStep) -> None:
        self._move(step.arm, step.values["?q2"], {}, 1.0)

    def _transfer(self, step: PlanStep) -> None:
        arm, obj = step.arm, step.arguments["?o"]
        self._check_in_hand(arm, obj, self.observe())
        self._move(arm, step.values["?q2"], {arm: obj}, 0.0, self.settings.holding_speed)
        # lost on the way (knocked out, slipped): the fingers closed on nothing
        if self.cell.joint_positions()[GRIPPER[arm]] < self.settings.grasp_min_opening:
            raise StepFailed(f"transfer {obj}: the {arm} gripper closed on nothing on the way")

    def _check_plan_poses(self, plan: Plan, index: int) -> None:
        """Before step `index`: each object that a later step of the plan picks from where it
        rested at planning (its first pick in the plan) is still seen resting there; one moved
        since (pushed, knocked) fails the step: the plan's grasps and motions were made for
        where it was. Moved: its centre seen more than plan_drift (xy) from the planned pose
        and a fifth of its points or more outside the footprint there (grown by a centimetre).
        A centre alone misleads: the peg under the arm that hovers to pick it, half hidden,
        was seen 5.3 cm along its length from where it lay, its points all within it. So is
        the pick of an object that a place-level already run set down where the plan picks it
        again: the plan's pose is the one it chose, not one seen."""
        picked: set[str] = set()
        scene = None
        for k, step in enumerate(plan.steps):
            obj = step.arguments.get("?o")
            if step.action == "place-level" and k < index:
                picked.discard(obj)  # it lies where it was set down: its next pick is checked
            if step.action != "pick" or obj in picked:
                continue
            picked.add(obj)
            if k < index or "?p" not in step.values:
                continue
            scene = scene or self.observe()
            seen = scene.objects.get(obj)
            if seen is None or not seen.resting:  # hidden, or in hand: nothing to compare
                continue
            planned = np.asarray(step.values["?p"], dtype=np.float64)
            off = float(np.linalg.norm(seen.centre[:2] - planned[:2]))
            if off > self.settings.plan_drift and outside_footprint(seen, planned) >= 0.2:
                raise StepFailed(
                    f"{obj} seen {off * 100:.1f} cm from where the plan picks it "
                    f"(step {k + 1}, {step.label}): moved since the plan was made"
                )

    def _check_in_hand(self, arm: str, obj: str, scene: PlanningScene) -> None:
        """Before carrying `obj`: the gripper has not closed on nothing, and the object, where
        it is seen, is at the gripper (xy within held_agreement plus its half length, its top
        no lower than the gripper less that and its height). A handover that dropped the cube
        was taken for done, the taker then carried nothing and swept the cube off the table."""
        if scene.q[GRIPPER[arm]] < self.settings.grasp_min_opening:
            raise StepFailed(f"transfer {obj}: the {arm} gripper closed on nothing")
        seen = scene.objects.get(obj)
        # hidden in the hand, out of view, or not measured in this frame (an earlier
        # measurement stood in for it, or a fragment that cannot be of it): the motion goes on
        if seen is None or seen.unmeasured:
            return
        centre = gripper_poses(scene.q)[arm].position
        tolerance = self.settings.held_agreement
        off = float(np.linalg.norm(seen.centre[:2] - centre[:2]))
        low = float(centre[2] - seen.top)
        if off > tolerance + float(seen.half_extents[0]) or low > tolerance + 2 * float(
            seen.half_extents[2]
        ):
            raise StepFailed(
                f"transfer {obj}: not in the {arm} gripper (seen {off * 100:.0f} cm beside "
                f"and {low * 100:.0f} cm below it)"
            )

    def _approach_poses(self, step: PlanStep) -> list[Pose]:
        return list(step.values["?t"]["approach"])

    def _pick(self, step: PlanStep) -> None:
        arm, obj = step.arm, step.arguments["?o"]
        # The grasp is fixed against the object as last seen resting while nothing had moved
        # it (`resting`, kept by `observe` while it is untouched): here, with the gripper over
        # it, the arm hides it (in half the handoff's dev trials no resting view, so no held
        # account), or leaves a fragment of it. An object moved since (a failed pick) is
        # taken as seen now. The view is of the old place once it is picked: dropped.
        untouched = obj not in self.touched
        now = self.observe().objects.get(obj)
        before = self.resting.pop(obj, now) if untouched else now
        self.touched.add(obj)
        self.unchecked.pop(obj, None)  # picking it checks that it is there
        q_arm = self.cell.joint_positions()[ARM_JOINTS[arm]]
        approach = self._approach_poses(step)
        if (set_down := self.set_down.pop(obj, None)) is not None:
            approach = self._onto_seen(arm, obj, approach, *set_down)
        try:
            trajectory, _ = pick_trajectory(
                arm,
                approach,
                q_arm,
                self._velocity(),
                lift_height=self.settings.lift_height,
                speed=self.settings.speed,
            )
        except PrimitiveError as exc:
            raise StepFailed(f"pick {obj}: {exc}") from exc
        self._run(arm, trajectory)
        opening = self.cell.joint_positions()[GRIPPER[arm]]
        if opening < self.settings.grasp_min_opening:
            raise StepFailed(f"pick {obj}: the {arm} gripper closed on nothing")
        scene = self.observe()
        seen = scene.objects.get(obj)
        # not measured after the lift (where it rested stood in for it): no verdict, as unseen
        if seen is not None and not seen.unmeasured and not self._lifted(before, seen):
            raise StepFailed(f"pick {obj}: still on the table after the lift")
        if before is not None and before.resting:
            gripper = gripper_poses(scene.q)[arm]
            self.holding.picked(
                arm, obj, HeldObject.picked(before, self.settings.lift_height, gripper)
            )

    def _onto_seen(
        self, arm: str, obj: str, approach: list[Pose], planned: np.ndarray, seen
    ) -> list[Pose]:
        """The approach of a pick of `obj` that a place-level set down at `planned`, moved
        rigidly onto where it was `seen` resting then (its centre across the table, its yaw by
        the nearest turn that leaves it looking the same), from where the gripper is now. The
        set-down lands the object where the grasp of the first pick puts it, and that grasp
        was measured against the leaning object's perceived frame (its centre read 11 mm off
        along a peg's axis on one dev seed): picked again at the plan's pose, the peg was
        held outside the insertion's 8 mm grasp window and the insertion, claimed, was not
        (tilted dev seed 7003)."""
        from svip.planning.streams import symmetry_turns

        off = float(seen.yaw - planned[3])
        turn = min((math.remainder(off - t, 2 * math.pi) for t in symmetry_turns(obj)), key=abs)
        there = np.array([seen.centre[0], seen.centre[1], planned[2], planned[3] + turn])
        T = pose_matrix(there) @ np.linalg.inv(pose_matrix(planned))
        moved = [Pose(T[:3, :3] @ P.position + T[:3, 3], T[:3, :3] @ P.rotation) for P in approach]
        self.say(
            f"pick {obj}: taken where it is seen, {np.linalg.norm(T[:2, 3]) * 100:.1f} cm and "
            f"{math.degrees(turn):.1f} deg from where it was set down"
        )
        here = gripper_poses(self.cell.joint_positions())[arm]
        return [here, *moved]

    def _lifted(self, before, after) -> bool:
        """Whether a pick lifted the object (`lifted`, its declared height, half the lift)."""
        height = 2.0 * declared_half_height(after.name)
        return lifted(before, after, 0.5 * self.settings.lift_height, height)

    def _tip_turn(self, step: PlanStep, approach: list) -> float:
        """A drop's turn of the open gripper: fingers that close vertically (the handoff's
        taker holds the cube between a finger above and one below) leave the object lying on
        the lower finger when they open, and backing off drags it out over the wall."""
        if step.action != "drop" or not approach:
            return 0.0
        closing = approach[-1].rotation[:, 1]  # the fingers' closing axis, world frame
        return self.settings.drop_tip if abs(closing[2]) > math.cos(math.pi / 4) else 0.0

    def _place(self, step: PlanStep) -> None:
        arm, obj = step.arm, step.arguments["?o"]
        q = np.asarray(step.values["?q"], dtype=np.float64)
        q_arm = self.cell.joint_positions()[ARM_JOINTS[arm]]
        if not self._at(q_arm, q):
            # a place straight after a pick (the plan puts back what it just picked: CanMove
            # lets no arm move twice in a row) starts where the pick lifted the object, not at
            # the approach's start: carried there first, else its first tick is a jump
            self._move(arm, q, {arm: obj}, 0.0, self.settings.holding_speed)
            q_arm = self.cell.joint_positions()[ARM_JOINTS[arm]]
        approach = self._approach_poses(step)
        try:
            trajectory, _ = place_trajectory(
                arm,
                approach,
                q_arm,
                self._velocity(),
                retreat=self.settings.release_retreat,
                settle_s=self.settings.release_settle_s,
                speed=self.settings.holding_speed,  # lowered slowly; backed off gently
                tip_turn=self._tip_turn(step, approach),
            )
        except PrimitiveError as exc:
            raise StepFailed(f"place {obj}: {exc}") from exc
        self._run(arm, trajectory)
        self.holding.released(arm)
        self.touched.discard(obj)  # let go of: it rests where it is next seen resting
        # back where the plan has the arm after a place (its approach start): hovering over the
        # object it let go, it would be in the way of a handover's pick by the other arm
        self._move(arm, np.asarray(step.values["?q"], dtype=np.float64), {}, 1.0)
        scene = self.observe()
        target = pose_matrix(step.values["?p"])[:3, 3]
        seen = scene.objects.get(obj)
        if seen is None:  # under the gripper that let it go: checked once it is seen again
            self.say(f"place {obj}: hidden after the release; checked when it is seen")
            self.unchecked[obj] = target
            return
        if step.action == "drop":
            self._check_dropped(obj, step.arguments["?r"], seen)
            return
        self._check_placed(obj, target, seen)

    def _place_level(self, step: PlanStep) -> None:
        """A leaning object just picked (the arm where the pick lifted it) is turned level in
        the air, lowered onto the table at the plan's level placement ?p (beside where it
        leaned, sample-level-placement) and let go of; the arm then goes where the plan has it
        (?q), as after a place, and the object must be seen there. Not a motion planned by
        OMPL: a carried object may tilt at most carry_max_tilt from how it was picked, and
        the turn is its whole lean (20-34 deg). The grasp is the one the pick made (the held
        account's, in the object's pitched frame), else, where the lean went unread at the
        pick (the arm over the peg hid part of it, once in ten dev trials), the one of the
        plan's pose ?p0 lifted by the pick to where the gripper is."""
        arm, obj = step.arm, step.arguments["?o"]
        q = self.cell.joint_positions()
        gripper = gripper_poses(q)[arm]
        held = self.holding.held.get(arm)
        if held is not None and held[0] == obj and held[1].model.pitch:
            grasp = held[1].grasp
        else:
            lifted = np.asarray(step.values["?p0"], dtype=np.float64).copy()
            lifted[2] += self.settings.lift_height
            grasp = np.linalg.inv(pose_matrix(lifted)) @ gripper.matrix
        release = pose_matrix(np.asarray(step.values["?p"], dtype=np.float64)) @ grasp
        poses = level_turn_poses(gripper, release, self.settings.lift_height)
        try:
            trajectory, _ = place_trajectory(
                arm, poses, q[ARM_JOINTS[arm]], self._velocity(),
                retreat=self.settings.release_retreat,
                settle_s=self.settings.release_settle_s,
                speed=self.settings.holding_speed,
            )  # fmt: skip
        except PrimitiveError as exc:
            raise StepFailed(f"place-level {obj}: {exc}") from exc
        self._run(arm, trajectory)
        self.holding.released(arm)
        self.touched.discard(obj)  # let go of: it rests where it is next seen resting
        # out of the top camera's view to see where it landed (an arm hovering over the peg
        # hid part of it, seen 5.3 cm along its length from where it lay), then where the plan
        # has it (the approach of its next pick)
        try:
            start = np.asarray(cell_config().start_arm, dtype=np.float64)
            self._move(arm, start, {}, 1.0, make_way=False)
        except StepFailed as exc:
            self.say(f"place-level {obj}: the {arm} arm stays ({exc})")
        planned = np.asarray(step.values["?p"], dtype=np.float64)
        seen = self.observe().objects.get(obj)
        self._move(arm, np.asarray(step.values["?q"], dtype=np.float64), {}, 1.0)
        if seen is None:
            self.say(f"place-level {obj}: hidden after the release; checked when it is seen")
            self.unchecked[obj] = planned[:3]
            return
        self._check_placed(obj, planned[:3], seen)
        if seen.resting and not seen.pitch:
            self.set_down[obj] = (planned, seen)

    def _place_joined(self, step: PlanStep) -> None:
        """Both arms set a joined pair down on a region (the inserted peg and socket, each arm
        holding one): a straight carry of both grippers on one clock by the same shift, which
        brings the first part's centre over the plan's pose and the lower part's floor
        joined_release above the region, from the measured joints and the parts as perceived
        (the plan's grasps are the ones before the skill that joined them); then each gripper
        opens in place in turn, the partner's first, and backs off along its axis. Both parts
        must then be seen on the region."""
        arms = (step.arguments["?h"], step.arguments["?h2"])
        objs = (step.arguments["?o"], step.arguments["?o2"])
        region = step.arguments["?r"]
        self._hold()
        scene = self.observe()
        seen = {o: scene.objects.get(o) for o in objs}
        if missing := [o for o, v in seen.items() if v is None]:
            raise StepFailed(f"place-joined: {', '.join(missing)} not seen")
        for arm, obj in zip(arms, objs, strict=True):
            if scene.q[GRIPPER[arm]] < self.settings.grasp_min_opening:
                raise StepFailed(f"place-joined {obj}: the {arm} gripper closed on nothing")
        regions = {r.name: r for r in self.planner.all_regions()}
        surface = regions[region].z if region in regions else 0.0
        objects = cell_config().objects
        floor = min(float(seen[o].centre[2]) - objects[o].rest_z for o in objs)
        target = np.asarray(step.values["?p"], dtype=np.float64)
        shift = np.r_[
            target[:2] - seen[objs[0]].centre[:2],
            surface + self.planner.settings.joined_release - floor,
        ]
        q = self.cell.joint_positions()
        try:
            paths = joined_carry({a: q[ARM_JOINTS[a]] for a in arms}, shift)
        except PrimitiveError as exc:
            raise StepFailed(f"place-joined: {exc}") from exc
        together = joined_timing(paths, 0.0, self._velocity(), self.settings.holding_speed)
        try:
            self.cell.run_trajectories(together)
        except ValueError as exc:
            raise StepFailed(f"place-joined: trajectories refused ({exc})") from exc
        for arm in reversed(arms):  # the partner lets go first, then the arm that held the base
            q = self.cell.joint_positions()
            path = np.vstack([q[ARM_JOINTS[arm]]] * 2)
            opening = np.array([q[GRIPPER[arm]], 1.0])
            self._run(arm, timed(path, opening, self._velocity(), self.settings.speed))
            self.holding.released(arm)
        for arm in arms:
            q = self.cell.joint_positions()
            try:
                back = back_off_trajectory(
                    arm, q[ARM_JOINTS[arm]], self._velocity(), self.settings.release_retreat,
                    self.settings.speed,
                )  # fmt: skip
            except PrimitiveError as exc:
                raise StepFailed(f"place-joined: {arm} cannot back off ({exc})") from exc
            self._run(arm, back)
        self.touched.difference_update(objs)  # let go of: they rest where they are next seen
        # both arms out of the top camera's view: hovering over the pair they hid part of the
        # peg, and through the graph the planner then saw neither (On peg pad) nor (Contact peg
        # socket) after the monitor had seen both (dev seed 7000)
        start = np.asarray(cell_config().start_arm, dtype=np.float64)
        for arm in arms:
            try:
                self._move(arm, start, {}, 1.0, make_way=False)
            except StepFailed as exc:
                self.say(f"place-joined: the {arm} arm stays ({exc})")
        scene = self.observe()
        for obj, pose in zip(objs, ("?p", "?p2"), strict=True):
            part = scene.objects.get(obj)
            if part is None:
                self.say(f"place-joined {obj}: hidden after the release; checked when it is seen")
                self.unchecked[obj] = pose_matrix(step.values[pose])[:3, 3]
            elif region in regions and not regions[region].contains_xy(part.centre):
                raise StepFailed(f"place-joined {obj}: seen outside {region}")

    def _check_dropped(self, obj: str, container: str, seen) -> None:
        """A drop lets go above the container: the object falls (and a tipped release pushes
        it a few centimetres), so it is checked inside the container, not at the release."""
        regions = {r.name: r for r in self.planner.all_regions()}
        region = regions.get(container)
        if region is not None and not region.contains_xy(seen.centre):
            raise StepFailed(f"drop {obj}: seen outside {container}")

    def _check_placed(self, obj: str, target: np.ndarray, seen) -> None:
        off = float(np.linalg.norm(seen.centre[:2] - target[:2]))
        if off > self.settings.place_tolerance:
            raise StepFailed(f"place {obj}: {off * 100:.1f} cm from where it should be")

    def _check_unchecked(self) -> None:
        """Placed objects that were hidden after their release, checked once they are seen."""
        if not self.unchecked:
            return
        scene = self.observe()
        for obj, target in list(self.unchecked.items()):
            seen = scene.objects.get(obj)
            if seen is not None and seen.resting:
                del self.unchecked[obj]
                self._check_placed(obj, target, seen)

    def _learned(self, step: PlanStep, seed: int) -> None:
        policy = self.policies.get(step.action)
        if policy is None:
            raise StepFailed(f"no learned policy for skill '{step.action}'")
        effect = self.effects.get(step.action)
        if effect is None:
            raise StepFailed(
                f"no observable effect of skill '{step.action}' (its effect.json, written by "
                "`svip segment`): the executive could not tell when it is done"
            )
        objects = tuple(getattr(policy, "objects", ()) or effect.objects)
        self.touched.update(objects)
        for name in objects:  # moved by the skill: their resting views are of the old place
            self.resting.pop(name, None)
        t0 = time.perf_counter()
        seen = self.cell.run_policy(
            policy,
            objects,
            self.settings.policy_timeout_s,
            seed,
            effect,
            account=lambda scene: self.holding.account(scene, self.say),
        )
        self.say(
            f"policy {step.action}: {'effect seen' if seen else 'timed out'} "
            f"({time.perf_counter() - t0:.1f} s wall)"
        )
        if not seen:
            raise StepFailed(
                f"{step.action}: its effect was not seen within "
                f"{self.settings.policy_timeout_s:.0f} s"
            )
        self.done.add(step.action)
        self._open_released(effect)
        self._check_taken(step.action, effect)

    def _check_taken(self, skill: str, effect) -> None:
        """The arms a skill's effect has take the object (the handoff's taker) still hold
        something once the giver has let go: one whose gripper then reads below
        grasp_min_opening closed on nothing, the skill is not done, and the step fails (the
        executive replans). The effect can be seen on a miss: the taker's fingers passing the
        cube's width (0.2-0.5) while the squeezed cube flew up beside them read as AtGrasp for
        two frames, and the trial ended with the taker closed at 0.01 and the goal claimed
        (docs/decisions.md, "A taker comes into a handoff along its axis")."""
        q = self.cell.joint_positions()
        for arm in getattr(effect, "added", ()):
            if q[GRIPPER[arm]] < self.settings.grasp_min_opening:
                self.done.discard(skill)
                raise StepFailed(
                    f"{skill}: the {arm} gripper closed on nothing once its effect was seen"
                )

    def _open_released(self, effect) -> None:
        """The arms a skill's effect frees (the handoff's giver) open their grippers where they
        are. A policy stopped when its effect is seen leaves each gripper at its last command:
        a giver that closed again (to 0.41) around the cube the taker held was AtGrasp by the
        scene graph once more, both arms held the cube for the planner, and the taker's next
        motion found no path."""
        q = self.cell.joint_positions()
        for arm in getattr(effect, "removed", ()):
            if q[GRIPPER[arm]] >= 1.0 - 1e-3:
                continue
            path = np.vstack([q[ARM_JOINTS[arm]]] * 2)
            opening = np.array([q[GRIPPER[arm]], 1.0])
            self._run(arm, timed(path, opening, self._velocity(), self.settings.speed))
