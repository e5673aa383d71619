"""The SViP planner: the domain generated from the demonstrations (the skills' BiOperations and
the motion primitives, as PDDL + streams), the initial state from the current scene graph, a
goal formula, and the focused TAMP loop with the robot's streams. Its answer is a Plan of typed
steps: motion primitives with their bound continuous values, and learned skills."""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pddl.parser.domain import DomainParser
from pddl.parser.problem import ProblemParser

from svip.config import config_path, load_yaml
from svip.files import FileError
from svip.planning.deadline import Deadline
from svip.planning.demonstration_models import pose7_to_matrix
from svip.planning.focused import FocusedPlanner, FocusedSettings, Problem, TampResult
from svip.planning.model_set import SkillModelSet, model_set
from svip.planning.scene import PlanningScene, pose_matrix
from svip.planning.skill_grasps import (
    SkillGrasps,
    demonstrated_end_grasps,
    load_skill_grasps,
    read_end_grasps,
)
from svip.planning.streams import SkillModels, StreamSettings, SViPStreams
from svip.scene_graph.builder import SceneGraphBuilder
from svip.scene_graph.settings import Region, load_scene_graph_config
from svip.seeds import check_seed
from svip.skills.operators import (
    PREDICATES,
    PRIMITIVES,
    DomainModel,
    StreamDecl,
    check_domain,
    start_grasp_roles,
)
from svip.skills.pddl import UnknownObjectError, parse_goal, parse_streams, problem_from_graph
from svip.skills.registry import SkillFolder, SkillRegistry
from svip.strips.task import ActionSchema, Axiom, GroundAction, format_atom, from_pddl

MOTION_PRIMITIVE, LEARNED_SKILL = "motion_primitive", "learned_skill"


DomainSource = SkillFolder | str | Path


def _domain_files(source: DomainSource) -> tuple[str, Path, Path, str | None]:
    """(where, domain.pddl, stream.pddl, the skill's name or None) of a skill folder, or of a
    plain folder with the two files (`svip segment`'s output: every skill it found)."""
    if isinstance(source, SkillFolder):
        return str(source.path), source.domain, source.streams, source.name
    folder = config_path(str(source))
    return str(folder), folder / "domain.pddl", folder / "stream.pddl", None


SEGMENT_HINT = "run `svip segment DEMOS --out DIR` and copy the skill's PDDL files"


def _parsed_file(path: Path, parse: Callable[[str], Any], what: str) -> Any:
    """parse(text of `path`); whatever the parser raises on a truncated, garbled or foreign
    file is a FileError naming it."""
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FileError(f"{path}: not a text file, so not {what}", SEGMENT_HINT) from exc
    try:
        return parse(text)
    except Exception as exc:  # the PDDL parser's errors have no common type
        problem = " ".join(str(exc).split())[:300] or type(exc).__name__
        raise FileError(f"{path}: not {what} ({problem})", SEGMENT_HINT) from exc


def _parse_domain(source: DomainSource) -> tuple[str, DomainModel, str | None]:
    where, domain_file, stream_file, skill = _domain_files(source)
    for f in (domain_file, stream_file):
        if not f.is_file():
            raise FileError(f"skill domain: {f} not found", SEGMENT_HINT)
    domain = _parsed_file(domain_file, DomainParser(), "a PDDL domain")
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
        tuple(_parsed_file(stream_file, parse_streams, "a PDDL stream file")),
    )
    return where, model, skill


def _united(kind: str, mine: dict, theirs: dict, where: str, first: str) -> None:
    """mine |= theirs, where a name in both must mean the same (else a ValueError)."""
    for name, value in theirs.items():
        if name in mine and mine[name] != value:
            raise ValueError(
                f"skill domains: {kind} '{name}' differs between {first} and {where}: "
                f"every skill folder must declare it the same (regenerate them with `svip segment`)"
            )
        mine.setdefault(name, value)


def load_domain(sources: DomainSource | Iterable[DomainSource]) -> DomainModel:
    """The planner's domain: the union of the skills' domains (domain.pddl + stream.pddl that
    `svip segment` wrote in each folder). Each skill's BiOperation comes from its own folder (a
    skill folder's domain must hold its skill, and no other); the motion primitives, derived
    predicates, streams and types that several declare must be identical (a ValueError names
    the first that is not); constants are united. Actions keep their order: the first
    folder's, then each later folder's skills."""
    if isinstance(sources, SkillFolder | str | Path):
        sources = [sources]
    parsed = [_parse_domain(s) for s in sources]
    if not parsed:
        raise ValueError("skill domains: no skill folder given")
    first, model, _ = parsed[0]
    types, constants = dict(model.types), {}
    actions: dict[str, ActionSchema] = {}
    origin: dict[str, str] = {}
    derived: dict[str, frozenset[Axiom]] = {}
    axioms: list[Axiom] = []
    streams: dict[str, StreamDecl] = {}
    for where, part, skill in parsed:
        own = [a.name for a in part.actions if a.name not in PRIMITIVES]
        if skill is not None and own != [skill]:
            raise FileError(
                f"{Path(where) / 'domain.pddl'}: the skill folder of '{skill}' must hold its "
                f"BiOperation '{skill}' and no other, has {own or 'none'}",
                SEGMENT_HINT,
            )
        _united("type", types, part.types, where, first)
        _united("constant", constants, part.constants, where, first)
        for action in part.actions:
            if action.name not in PRIMITIVES and action.name in actions:
                raise ValueError(
                    f"skill domains: skill '{action.name}' in both {origin[action.name]} and "
                    f"{where}; one folder per skill"
                )
            _united(
                "primitive", actions, {action.name: action}, where, origin.get(action.name, first)
            )
            origin.setdefault(action.name, where)
        # a derived predicate's rules, as a set (the PDDL parser gives them in no fixed order)
        rules: dict[str, frozenset[Axiom]] = {}
        for axiom in part.axioms:
            rules[axiom.head[0]] = rules.get(axiom.head[0], frozenset()) | {axiom}
        new = [a for a in part.axioms if a.head[0] not in derived]
        _united("derived predicate", derived, rules, where, first)
        axioms.extend(new)
        _united("stream", streams, {s.name: s for s in part.streams}, where, first)
    united = DomainModel(
        model.name,
        types,
        constants,
        dict(PREDICATES),
        tuple(actions.values()),
        tuple(axioms),
        tuple(streams.values()),
    )
    check_domain(united)
    return united


def skill_facts(domain: DomainModel) -> set[tuple[str, ...]]:
    """The skills' role facts, read off their actions' preconditions (a domain read from the
    skill folders' PDDL has no segmented skills to take them from): BiArms(a, h_l, h_r) off
    SafeBiOp, BiHolds(a, h, o) of each object it starts holding off BiHoldGrasp, BiObject(a,
    h, o) of each object it ends holding off BiGrasp, BiPlaced(a, o) off BiPose."""
    facts = set()
    for action in domain.actions:
        for x in action.precondition:
            if not x.positive:
                continue
            if x.atom[0] == "SafeBiOp":
                facts.add(("BiArms", x.atom[1], x.atom[2], x.atom[3]))
            elif x.atom[0] == "BiHoldGrasp":
                facts.add(("BiHolds", x.atom[1], x.atom[2], x.atom[3]))
            elif x.atom[0] == "BiGrasp":
                facts.add(("BiObject", x.atom[1], x.atom[2], x.atom[3]))
            elif x.atom[0] == "BiPose":
                facts.add(("BiPlaced", x.atom[1], x.atom[2]))
    return facts


def leaning_facts(scene: PlanningScene) -> set[tuple[str, ...]]:
    """(Leaning o) of each object perceived resting at a lean: its pitch read from its own
    cloud (PerceivedObject.pitch, perception.yaml clouds.tilt), never the simulator's pose. A
    plan sets such an object down level (place-level) before it carries it: carried on as
    picked, the tilted peg slipped from the fingers before the insertion in 6 of 10 dev trials."""
    return {("Leaning", name) for name, obj in scene.objects.items() if obj.pitch}


def configured_skills(config: dict, where: str) -> tuple[str, ...]:
    """A planner YAML's `skills`: the names of the skill folders it plans with."""
    names = config.get("skills")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ValueError(f"{where}: 'skills' must list skill names, got {names!r}")
    return tuple(names)


def skill_names(domain: DomainModel) -> tuple[str, ...]:
    """The learned skills (BiOperations) of a domain: its actions that are no motion primitive."""
    return tuple(a.name for a in domain.actions if a.name not in PRIMITIVES)


def distinct_grasps(
    sample_grasp: Callable,
    fit: Callable[[str, str, np.ndarray], np.ndarray | None] | None = None,
    position_m: float = 5e-4,
    rotation: float = 2e-3,
    patience: int = 64,
):
    """sample-grasp without repeats, each grasp as `fit(arm, obj, g)` gives it.

    A grasp within `position_m` and `rotation` (matrix entries) of one it gave before is
    skipped: the learned generator samples a batch from one subset of the object's cloud, and
    its batch comes out nearly the same grasp eight times (a repeat that fails a test cost the
    search two more iterations each). `fit`: a grasp of an object a learned skill starts
    holding, by the arm that holds it there, as the skill can start from it (BiHoldGrasp):
    the grasp, one turned onto a demonstrated grasp (its trajectory turned with it, rigidly
    about the object's frame), or None: skipped. There the generator's socket grasps spread
    over +-10 degrees about the demonstrated axis, few of them within the skill's 2, and each
    one the search bound and tested grew every later search (xy-ood seed 12 planned for 60 s
    without finding one). After `patience` grasps skipped in a row it reports one failed
    attempt (None) and goes on."""

    def sample(arm: str, obj: str):
        given: list[np.ndarray] = []
        skipped = 0
        for out in sample_grasp(arm, obj):
            g = np.asarray(out[0], dtype=np.float64)
            repeat = any(
                np.max(np.abs(g[:3, 3] - h[:3, 3])) < position_m
                and np.max(np.abs(g[:3, :3] - h[:3, :3])) < rotation
                for h in given
            )
            if not repeat:
                given.append(g)
            fitted = None if repeat or fit is None else fit(arm, obj, g)
            if repeat or (fit is not None and fitted is None):
                skipped += 1
                if skipped >= patience:
                    skipped = 0
                    yield None
                continue
            skipped = 0
            if fitted is None or fitted is g or np.array_equal(fitted, g):
                yield out
            else:  # the whole approach turned as its grasp was
                turn = fitted @ np.linalg.inv(g)
                yield (fitted, turn @ np.asarray(out[1], dtype=np.float64), *out[2:])

    return sample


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


def _generalization(
    spec: dict,
) -> tuple[dict[str, tuple[str, ...]], dict[str, int], frozenset[str]]:
    """planner.yaml search.generalize: test -> [variables] or {vars: [...], after: N,
    unless_passed: bool}."""
    variables, after, unless_passed = {}, {}, set()
    for test, entry in spec.items():
        if isinstance(entry, dict):
            variables[test] = tuple(entry["vars"])
            if "after" in entry:
                after[test] = int(entry["after"])
            if entry.get("unless_passed"):
                unless_passed.add(test)
        else:
            variables[test] = tuple(entry)
    return variables, after, frozenset(unless_passed)


def stream_chain_depth(domain: DomainModel) -> int:
    """The longest chain of generators whose outputs feed each other in `domain` (a generator
    certifying a predicate that another's domain asks for feeds it): the levels of optimistic
    outputs a plan may need. The insertion's: sample-grasp, ik, plan-holding-motion (3); a
    handoff's taker carrying on: sample-biop-conf, sample-biop-grasp, ik, plan-holding-motion
    (4). A cycle counts once around (it stops at the number of generators)."""
    generators = [d for d in domain.streams if d.outputs]
    makes = {d.name: {a[0] for a in d.certified} for d in generators}
    needs = {d.name: {a[0] for a in d.domain} for d in generators}
    depth = dict.fromkeys(makes, 1)
    for _ in range(len(generators)):
        for name in depth:
            feeders = [depth[f] for f in depth if f != name and makes[f] & needs[name]]
            depth[name] = min(len(generators), 1 + max(feeders, default=0))
    return max(depth.values(), default=0)


def focused_settings(search: dict, domain: DomainModel) -> FocusedSettings:
    """The focused loop's settings from planner.yaml's `search` (eager tests the domain has no
    stream for are left out; the levels of optimistic outputs at least the domain's longest
    chain of generators)."""
    generalize, generalize_after_of, unless_passed = _generalization(search.get("generalize") or {})
    return FocusedSettings(
        max_depth=max(int(search["max_depth"]), stream_chain_depth(domain)),
        stream_cost=float(search["stream_cost"]),
        effort_weight=float(search["effort_weight"]),
        algorithm=search["algorithm"],
        heuristic=search["heuristic"],
        weight=float(search["weight"]),
        max_generator_failures=int(search["max_generator_failures"]),
        generalize=generalize,
        generalize_after=int(search.get("generalize_after", 3)),
        generalize_after_of=generalize_after_of,
        generalize_unless_passed=unless_passed,
        disabled_max_expanded=int(search.get("disabled_max_expanded", 500)),
        eager_tests=tuple(
            t for t in search.get("eager_tests") or () if t in {d.name for d in domain.streams}
        ),
        expensive=frozenset(search.get("expensive_streams") or ()),
        batch={k: int(v) for k, v in (search.get("batch") or {}).items()},
        max_detours=int(search.get("max_detours", 0)),
    )


class SViPPlanner:
    """Plans a goal from a perceived scene (`plan`), checks goals (`check_goal`, `goal_holds`).
    `skills`: the skill folders its domain was made of (`for_skills`, `from_config`): their
    start grasps and observable effects; a planner of a bare domain has none. `models`: each
    skill's learned models (a SkillModelSet with every skill of the domain), or one SkillModels
    that serves them all (the demonstration models of a skill dataset)."""

    def __init__(
        self,
        domain: DomainModel,
        models: SkillModels | SkillModelSet,
        config: dict | None = None,
        skill_grasps: SkillGrasps | None = None,
        skills: tuple[SkillFolder, ...] = (),
    ):
        self.domain = domain
        self.models = model_set(models, skill_names(domain))
        self.skills = tuple(skills)
        self.config = config or load_yaml("planner.yaml")
        self.settings = StreamSettings.load()
        self.trace: Callable[[str], None] | None = None  # the search's iterations, when set
        self.regions: tuple[Region, ...] = ()  # named regions beyond scene_graph.yaml's (pads)
        # the grasps the skills start from (test-biop-grasp): the demonstrations' (the
        # models' own skill dataset, else the skill folders' files, else planner.yaml's
        # skill_grasps.dataset)
        self.skill_grasps = skill_grasps or load_skill_grasps(
            self.config.get("skill_grasps") or {},
            start_grasp_roles(domain),
            self.models.dataset,
            [s.grasps for s in self.skills],
        )
        # the grasps the skills end with (sample-biop-grasp): the demonstrations' as well (the
        # skill folders' files, and the models' own skill dataset where it has them)
        self.end_grasps = read_end_grasps([s.grasps for s in self.skills if s.grasps.is_file()])
        if self.models.dataset is not None:
            self.end_grasps.update(demonstrated_end_grasps(self.models.dataset))
        if self.skill_grasps is None and start_grasp_roles(domain):
            warnings.warn(
                "no skill dataset for planner.yaml's skill_grasps: the grasps learned skills "
                "start from are not checked",
                stacklevel=2,
            )

    def sample_end_grasp(
        self, skill: str, arm: str, obj: str
    ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """sample-biop-grasp: the grasps skill `skill` ends with `arm` holding `obj` at, the
        demonstrated ones in turn (none: the demonstrations never ended so), each with a
        straight approach onto it (for putting the object down afterwards)."""
        for g in self.end_grasps.get((skill, arm, obj), ()):
            g = np.array(g, dtype=np.float64)
            yield g, self.straight_approach(g)

    def straight_approach(self, grasp: np.ndarray) -> np.ndarray:
        """An object-centric trajectory onto `grasp` (the gripper in the object's frame)
        straight down from the geometric grasp's approach height: how a grasp that no
        generator sampled (one a skill ended with, one held at planning time) is let go of
        and taken again."""
        rise = float(self.settings.geometric_grasp["approach_m"])
        poses = []
        for h in np.linspace(rise, 0.0, 5):
            T = np.eye(4)
            T[2, 3] = h
            poses.append(T @ grasp)
        return np.array(poses)

    def skill_grasp_ok(
        self, skill: str, arm: str, obj: str, grasp: np.ndarray, *where: np.ndarray | None
    ) -> bool:
        """test-biop-grasp: skill `skill` can start with `arm` holding `obj` at `grasp` (the
        gripper in the object's frame) as it is, not turned; `where`: (centre, unseen) as
        `skill_grasp_fit` takes them."""
        return self.skill_grasp_fit(skill, arm, obj, grasp, *where, snap=False) is not None

    def skill_grasp_fit(
        self,
        skill: str,
        arm: str,
        obj: str,
        grasp: np.ndarray,
        centre: np.ndarray | None = None,
        unseen: np.ndarray | None = None,
        snap: bool = True,
    ) -> np.ndarray | None:
        """A sampled grasp as skill `skill` can start from it: itself, or (with `snap`)
        turned onto a demonstrated one within the snap limits (SkillGrasps.fit), or None.
        `centre`: where the object's centre lies in its frame where it is not the frame's
        origin; `unseen`: a direction (object frame) along which it is not known (see
        `object_centres`)."""
        if self.skill_grasps is None:
            return np.asarray(grasp, dtype=np.float64)
        g = np.array(grasp, dtype=np.float64)
        if centre is not None:
            g[:3, 3] -= centre
        if snap:
            fitted = self.skill_grasps.fit(skill, arm, obj, g, unseen)
        else:
            fitted = g if self.skill_grasps.handles(skill, arm, obj, g, unseen) else None
        if fitted is not None and centre is not None:
            fitted = fitted.copy()
            fitted[:3, 3] += centre
        return fitted

    @staticmethod
    def object_centres(scene: PlanningScene) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
        """Each object's centre in its frame, and the direction (its frame's up) along which
        that is unknown, or None. Perception stands an object's box on the table below its
        visible top, and puts its frame at the box's centre: a lifted object's frame lies half
        its lift below it (at the insertion's start 6-7 cm). The planner keeps that frame (the
        held grasp, the carried shape and the placements all use it); the demonstrated grasps
        were taken from objects resting on the table, where frame and centre coincide. Its
        centre is half its height below its top, where the height was seen while it rested;
        a lifted object's that never was is unknown along the vertical."""
        held = {e.child for e in scene.scene_graph().edges if e.predicate == "AtGrasp"}
        out = {}
        for name, obj in scene.objects.items():
            T_inv = np.linalg.inv(pose_matrix(obj.pose))
            centre = np.array(obj.shape().position, dtype=np.float64)
            unseen = None
            if obj.height is not None:
                centre[2] = obj.top - 0.5 * obj.height
            elif name in held:
                unseen = np.array([0.0, 0.0, 1.0])
            out[name] = (T_inv[:3, :3] @ centre + T_inv[:3, 3], unseen)
        return out

    def all_regions(self) -> tuple[Region, ...]:
        """The named regions a goal may use: the scene graph's and the planner's own."""
        return (*load_scene_graph_config().regions, *self.regions)

    def containers(self) -> frozenset[str]:
        """The named regions objects are dropped into (a bin: In(bin, o)), not placed on."""
        return frozenset(r.name for r in self.all_regions() if r.container)

    def scene_graph(self, scene: PlanningScene):
        """Gr(s) of a scene with the planner's named regions."""
        config = load_scene_graph_config().with_regions(self.all_regions())
        return scene.scene_graph(SceneGraphBuilder(config))

    def goal_holds(self, goal: str, scene: PlanningScene, done: Callable[[str], bool]) -> bool:
        """Whether the goal holds in a scene as perceived: its atoms in Pr(Gr(s)), and
        (DoneBiOp a) as `done(a)` says (the skill's own success check). A goal about an object
        that is not seen (knocked off the table) does not hold."""
        try:
            problem = problem_from_graph(
                self.scene_graph(scene), self.domain, goal, containers=self.containers()
            )
        except UnknownObjectError:
            return False
        for x in problem.goal:
            held = done(x.atom[1]) if x.atom[0] == "DoneBiOp" else x.atom in problem.init
            if held != x.positive:
                return False
        return True

    @classmethod
    def for_skills(
        cls,
        skills: Iterable[SkillFolder],
        models: SkillModels | SkillModelSet,
        config: dict | None = None,
    ) -> SViPPlanner:
        """The planner of these skill folders: their union domain, grasps and effects."""
        skills = tuple(skills)
        return cls(load_domain(skills), models, config, skills=skills)

    @classmethod
    def from_config(
        cls, models: SkillModels, registry: SkillRegistry, name: str = "planner.yaml"
    ) -> SViPPlanner:
        """The planner of a planner YAML: its `skills` (names) looked up in `registry`."""
        config = load_yaml(name)
        return cls.for_skills(registry.select(configured_skills(config, name)), models, config)

    def check_goal(self, goal: str, scene: PlanningScene) -> None:
        """ValueError for an unknown predicate or object, or a syntax error in the goal."""
        objects = {n: "obj" for n in scene.objects}
        objects |= {r.name: "region" for r in self.all_regions()}
        parse_goal(goal, self.domain, objects)

    def plan(
        self,
        scene: PlanningScene,
        goal: str | None = None,
        time_limit: float | None = None,
        seed: int = 0,
        done: frozenset[str] | set[str] = frozenset(),
    ) -> PlanResult:
        """A plan for `goal` from `scene`; `done` names the skills already seen done (their
        DoneBiOp holds in the initial state: a replan after them does not repeat them).
        ValueError for a seed outside 0..MAX_SEED (svip.seeds)."""
        t0 = time.perf_counter()
        seed = check_seed(seed)
        goal = goal or self.config["goal"]
        time_limit = float(time_limit or self.config["time_limit_s"])
        # One deadline for the whole call, the search's and every stream's: a plan then ends
        # within one stream call of its limit (a learned sampler's batch, a motion capped by
        # what is left), where fixed per-call times let it run seconds past it.
        deadline = Deadline(t0 + time_limit)
        init = skill_facts(self.domain) | {("DoneBiOp", skill) for skill in done}
        init |= leaning_facts(scene)
        problem = problem_from_graph(
            self.scene_graph(scene),
            self.domain,
            goal,
            extra_init=init,
            containers=self.containers(),
        )
        values = self._initial_values(problem, scene)
        regions = {r.name: r for r in self.all_regions()}
        models = self.models.within(deadline)  # a learned service waits no longer
        streams = SViPStreams(scene, models, self.settings, seed, regions, deadline)
        if self.skill_grasps is not None:
            streams.start_holds = {
                (skill, arm): (obj, self.skill_grasps.typical(skill, arm, obj))
                for skill, arm, obj in self.skill_grasps.roles
            }
        implementations = streams.as_dict()
        centres = self.object_centres(scene)

        def biop_grasp(skill: str, arm: str, obj: str, g: np.ndarray) -> bool:
            return self.skill_grasp_ok(skill, arm, obj, g, *centres.get(obj, (None, None)))

        roles = start_grasp_roles(self.domain)

        def fit(arm: str, obj: str, g: np.ndarray) -> np.ndarray | None:
            # the grasp as the first skill that starts with `arm` holding `obj` can start
            # from it (None: none can); a grasp only one skill can start from is that skill's
            # (each skill's own test-biop-grasp checks it), not dropped for the others
            skills = [a for a, h, o in roles if (h, o) == (arm, obj)]
            for skill in skills:
                fitted = self.skill_grasp_fit(skill, arm, obj, g, *centres.get(obj, (None, None)))
                if fitted is not None:
                    return fitted
            return None if skills else g

        implementations["sample-grasp"] = distinct_grasps(implementations["sample-grasp"], fit)
        implementations["test-biop-grasp"] = biop_grasp
        implementations["sample-biop-grasp"] = self.sample_end_grasp
        # the arm holds the object at the grasp the skill ends with where the skill leaves it:
        # true of every end grasp by construction (the executive measures the real one)
        implementations["test-biop-end-conf"] = lambda *_values: True
        settings = focused_settings(self.config["search"], self.domain)
        planner = FocusedPlanner(self.domain, implementations, settings, trace=self.trace)
        init, objects = set(problem.init), dict(problem.objects)
        self._held_grasp_trajectories(init, objects, values, scene)
        tamp = Problem(init, objects, values, tuple(problem.goal))
        result: TampResult = planner.solve(tamp, time_limit, deadline=deadline)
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
            values[tau] = self.straight_approach(values[g])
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
                values[symbol] = pose7_to_matrix(np.asarray(value, dtype=np.float64))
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
