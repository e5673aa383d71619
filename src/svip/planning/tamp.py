"""The SViP planner: the domain generated from the demonstrations (the skills' BiOperations and
the motion primitives, as PDDL + streams), the initial state from the current scene graph, a
goal formula, and the focused TAMP loop with the robot's streams. Its answer is a Plan of typed
steps: motion primitives with their bound continuous values, and learned skills."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pddl.parser.domain import DomainParser
from pddl.parser.problem import ProblemParser

from svip.config import config_path, load_yaml
from svip.planning.focused import FocusedPlanner, Problem, TampResult
from svip.planning.scene import PlanningScene
from svip.planning.streams import SkillModels, StreamSettings, SViPStreams
from svip.planning.symbolic import GroundAction, format_atom, from_pddl
from svip.scene_graph.builder import SceneGraphBuilder
from svip.scene_graph.settings import Region, load_scene_graph_config
from svip.skills.operators import PREDICATES, PRIMITIVES, DomainModel, check_domain
from svip.skills.pddl import UnknownObjectError, parse_goal, parse_streams, problem_from_graph

MOTION_PRIMITIVE, LEARNED_SKILL = "motion_primitive", "learned_skill"


def load_domain(folder: str | Path) -> DomainModel:
    """The domain written by `svip segment` (domain.pddl + stream.pddl in `folder`)."""
    folder = config_path(str(folder))
    domain_file, stream_file = folder / "domain.pddl", folder / "stream.pddl"
    for f in (domain_file, stream_file):
        if not f.is_file():
            raise ValueError(f"skill domain: {f} not found (make it with `svip segment`)")
    domain = DomainParser()(domain_file.read_text())
    probe = ProblemParser()(
        f"(define (problem probe) (:domain {domain.name}) (:init) (:goal (and)))"
    )
    task = from_pddl(domain, probe)
    model = DomainModel(
        str(domain.name),
        dict(task.types),
        dict(task.objects or {}),
        dict(PREDICATES),
        task.actions,
        task.axioms,
        tuple(parse_streams(stream_file.read_text())),
    )
    check_domain(model)
    return model


def skill_facts(domain: DomainModel) -> set[tuple[str, ...]]:
    """BiArms(a, h_l, h_r) of every skill, read off its SafeBiOp precondition."""
    facts = set()
    for action in domain.actions:
        for x in action.precondition:
            if x.atom[0] == "SafeBiOp" and x.positive:
                facts.add(("BiArms", x.atom[1], x.atom[2], x.atom[3]))
    return facts


@dataclass(frozen=True)
class PlanStep:
    kind: str  # motion_primitive | learned_skill
    action: str
    arguments: dict[str, str]  # parameter -> object
    values: dict[str, Any]  # parameter -> continuous value (for continuous parameters)

    @property
    def label(self) -> str:
        shown = [v for k, v in self.arguments.items() if k in ("?h", "?o")]
        return f"{self.action}({','.join(shown)})" if shown else self.action

    @property
    def arm(self) -> str | None:
        return self.arguments.get("?h")


@dataclass
class Plan:
    goal: str
    steps: list[PlanStep]
    planning_time: float

    def skeleton(self) -> list[str]:
        return [s.label for s in self.steps]

    def __len__(self) -> int:
        return len(self.steps)


@dataclass
class PlanResult:
    plan: Plan | None
    reason: str
    planning_time: float
    iterations: int = 0
    stream_calls: dict[str, int] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        return self.plan is not None


def _grasp_matrix(value: np.ndarray) -> np.ndarray:
    from svip.cell.kinematics import Pose

    v = np.asarray(value, dtype=np.float64)
    pose = Pose.from_quaternion(v[:3], v[3:7])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = pose.rotation, pose.position
    return T


def _generalization(spec: dict) -> tuple[dict[str, tuple[str, ...]], dict[str, int]]:
    """planner.yaml search.generalize: test -> [variables] or {vars: [...], after: N}."""
    variables, after = {}, {}
    for test, entry in spec.items():
        if isinstance(entry, dict):
            variables[test] = tuple(entry["vars"])
            if "after" in entry:
                after[test] = int(entry["after"])
        else:
            variables[test] = tuple(entry)
    return variables, after


class SViPPlanner:
    def __init__(self, domain: DomainModel, models: SkillModels, config: dict | None = None):
        self.domain = domain
        self.models = models
        self.config = config or load_yaml("planner.yaml")
        self.settings = StreamSettings.load()
        self.trace: Callable[[str], None] | None = None  # the search's iterations, when set
        self.regions: tuple[Region, ...] = ()  # named regions beyond scene_graph.yaml's (pads)

    def scene_graph(self, scene: PlanningScene):
        """Gr(s) of a scene with the planner's named regions."""
        config = load_scene_graph_config()
        config = config.with_regions((*config.regions, *self.regions))
        return scene.scene_graph(SceneGraphBuilder(config))

    def goal_holds(self, goal: str, scene: PlanningScene, done: Callable[[str], bool]) -> bool:
        """Whether the goal holds in a scene as perceived: its atoms in Pr(Gr(s)), and
        (DoneBiOp a) as `done(a)` says (the skill's own success check). A goal about an object
        that is not seen (knocked off the table) does not hold."""
        try:
            problem = problem_from_graph(self.scene_graph(scene), self.domain, goal)
        except UnknownObjectError:
            return False
        for x in problem.goal:
            held = done(x.atom[1]) if x.atom[0] == "DoneBiOp" else x.atom in problem.init
            if held != x.positive:
                return False
        return True

    @classmethod
    def from_config(cls, models: SkillModels, name: str = "planner.yaml") -> SViPPlanner:
        config = load_yaml(name)
        return cls(load_domain(config["skills"]), models, config)

    def check_goal(self, goal: str, scene: PlanningScene) -> None:
        """ValueError for an unknown predicate or object, or a syntax error in the goal."""
        objects = {n: "obj" for n in scene.objects}
        config = load_scene_graph_config()
        objects |= {r.name: "region" for r in (*config.regions, *self.regions)}
        parse_goal(goal, self.domain, objects)

    def plan(
        self,
        scene: PlanningScene,
        goal: str | None = None,
        time_limit: float | None = None,
        seed: int = 0,
    ) -> PlanResult:
        t0 = time.perf_counter()
        goal = goal or self.config["goal"]
        time_limit = float(time_limit or self.config["time_limit_s"])
        problem = problem_from_graph(
            self.scene_graph(scene), self.domain, goal, extra_init=skill_facts(self.domain)
        )
        values = self._initial_values(problem, scene)
        regions = {r.name: r for r in (*load_scene_graph_config().regions, *self.regions)}
        streams = SViPStreams(scene, self.models, self.settings, seed, regions)
        search = self.config["search"]
        generalize, generalize_after_of = _generalization(search.get("generalize") or {})
        planner = FocusedPlanner(
            self.domain,
            streams.as_dict(),
            max_depth=int(search["max_depth"]),
            stream_cost=float(search["stream_cost"]),
            effort_weight=float(search["effort_weight"]),
            algorithm=search["algorithm"],
            heuristic=search["heuristic"],
            weight=float(search["weight"]),
            max_generator_failures=int(search["max_generator_failures"]),
            generalize=generalize,
            generalize_after=int(search.get("generalize_after", 3)),
            generalize_after_of=generalize_after_of,
            trace=self.trace,
            disabled_max_expanded=int(search.get("disabled_max_expanded", 500)),
            eager_tests=tuple(search.get("eager_tests") or ()),
            expensive=tuple(search.get("expensive_streams") or ()),
            batch={k: int(v) for k, v in (search.get("batch") or {}).items()},
        )
        init, objects = set(problem.init), dict(problem.objects)
        self._held_grasp_trajectories(init, objects, values, scene)
        tamp = Problem(init, objects, values, tuple(problem.goal))
        result: TampResult = planner.solve(
            tamp, time_limit=max(0.1, time_limit - (time.perf_counter() - t0))
        )
        elapsed = time.perf_counter() - t0
        if result.plan is None:
            return PlanResult(None, result.reason, elapsed, result.iterations, result.stream_calls)
        steps = [self._step(a, result.values) for a in result.plan]
        return PlanResult(
            Plan(goal, steps, elapsed), "solved", elapsed, result.iterations, result.stream_calls
        )

    def _held_grasp_trajectories(self, init: set, objects: dict, values: dict, scene) -> None:
        """A grasp held at planning time (a replan mid-task) came with no trajectory: give it
        one straight down onto the grasp, so that the object can be placed (lowered onto its
        pose) and picked again; the object is PickedBy the arm where it is seen now (a Pose: the
        other arm's configurations are tested against it there), and the
        arm's configuration now is one that holds it at that grasp (GraspConf: the arm may
        carry it from there)."""
        rise = float(self.settings.geometric_grasp["approach_m"])
        conf_of = {a[1]: a[2] for a in init if a[0] == "AtConf"}
        for atom in [a for a in init if a[0] == "AtGrasp"]:
            arm, obj, g = atom[1:]
            if arm in conf_of:
                init.add(("GraspConf", arm, obj, g, conf_of[arm]))
            if obj in scene.objects:
                held = f"p_{obj}_held"
                values[held], objects[held] = scene.objects[obj].pose, "pose"
                init |= {("PickedBy", arm, obj, held), ("Pose", obj, held)}
            tau = f"tau_{arm}_{obj}_held"
            poses = []
            for h in np.linspace(rise, 0.0, 5):
                T = np.eye(4)
                T[2, 3] = h
                poses.append(T @ values[g])
            values[tau] = np.array(poses)
            objects[tau] = "traj"
            init.add(("GraspTraj", arm, obj, g, tau))

    def _initial_values(self, problem, scene: PlanningScene) -> dict[str, Any]:
        values: dict[str, Any] = {}
        pose_of = {a[2]: a[1] for a in problem.init if a[0] == "AtPose"}
        for symbol, (kind, value) in problem.values.items():
            if kind == "conf":
                values[symbol] = np.asarray(value, dtype=np.float64)[:6]
            elif kind == "pose":
                obj = pose_of.get(symbol)
                values[symbol] = scene.objects[obj].pose if obj in scene.objects else value
            elif kind == "grasp":
                values[symbol] = _grasp_matrix(value)
            else:
                values[symbol] = value
        return values

    def _step(self, action: GroundAction, values: dict[str, Any]) -> PlanStep:
        schema = self.domain.action(action.name)
        names = [p for p, _ in schema.parameters]
        arguments = dict(zip(names, action.args, strict=True))
        kind = MOTION_PRIMITIVE if action.name in PRIMITIVES else LEARNED_SKILL
        bound = {k: values[v] for k, v in arguments.items() if v in values}
        return PlanStep(kind, action.name, arguments, bound)


def describe(plan: Plan) -> str:
    return " ".join(plan.skeleton())


__all__ = [
    "LEARNED_SKILL",
    "MOTION_PRIMITIVE",
    "Plan",
    "PlanResult",
    "PlanStep",
    "SViPPlanner",
    "describe",
    "format_atom",
    "load_domain",
]
