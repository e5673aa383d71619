"""The focused TAMP algorithm (Garrett et al., "Sampling-based methods for factored task and
motion planning", 2018; "PDDLStream", 2020), reimplemented over the STRIPS search of svip.strips.

Streams bind the continuous parameters: a generator stream maps input objects to new output
objects and certifies facts about them (a grasp, an IK configuration, a motion); a test stream
certifies a fact about its inputs (IsReachable, SafeBiOp clearance). The loop:

1. Optimistic instantiation. Every stream instance whose domain facts hold in the known facts,
   or in facts that other optimistic instances would certify (up to `max_depth` levels), becomes
   a *stream action*: no arguments, its domain facts as precondition, its certified facts as
   effects, and a cost that grows with its effort (how often it was called and failed).
   Generator outputs are optimistic placeholder objects ('#q3').
2. Skeleton search. The symbolic search plans over the domain's actions plus the stream
   actions from the known facts: a plan skeleton that says which streams it relies on.
3. Binding. The stream actions of the plan are evaluated in order, with placeholders replaced
   by the real objects produced before them. Real outputs and certified facts are kept for the
   next iterations. A generator that yields nothing, or a test that fails, is fed back: its
   effort grows (a failed test is never assumed again), and the search runs again.
4. When every stream of a skeleton succeeds, the bound plan is checked against the known facts
   and returned.

"No plan" is returned when even the optimistic problem has none at the largest depth, or when the
time limit passes. Nothing here knows the robot: the streams are given as callables.
"""

from __future__ import annotations

import itertools
import time
from collections import defaultdict
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence, Sized
from dataclasses import dataclass, field
from typing import Any

from svip.planning.deadline import Deadline
from svip.skills.operators import DomainModel, StreamDecl, stream_variable_types
from svip.strips.search import solve, validate_plan
from svip.strips.task import (
    ActionSchema,
    Atom,
    GroundAction,
    Literal,
    PlanningTask,
    format_atom,
    is_variable,
)

OPTIMISTIC = "#"
STREAM_PREFIX = "stream:"

# A generator stream: inputs' values -> iterable of output-value tuples (lazily consumed).
# A test stream: inputs' values -> bool.
StreamFn = Callable[..., Any]


@dataclass
class StreamInstance:
    """One stream on real inputs, with its sampling state."""

    decl: StreamDecl
    inputs: tuple[str, ...]
    calls: int = 0
    failures: int = 0
    exhausted: bool = False
    result: bool | None = None  # tests: the answer once evaluated
    _iterator: Iterator[Any] | None = None
    _remaining: int | None = None  # outputs left of a stream that answered with a list

    @property
    def effort(self) -> float:
        return float(self.calls + 2 * self.failures)


def _failing(instances: Mapping[Any, StreamInstance], shown: int = 2) -> str:
    """The stream instances that failed most, for a "no plan" message: an unreachable goal
    under the streams' outputs so far is often a generator that kept failing (a grasp of a
    badly seen object), not a goal that no plan could reach."""
    failed = sorted(
        (i for i in instances.values() if i.failures), key=lambda i: (-i.failures, i.decl.name)
    )[:shown]
    if not failed:
        return ""
    named = ", ".join(
        f"({i.decl.name} {' '.join(i.inputs)}) {i.failures} of {i.calls}" for i in failed
    )
    return f"; failed most: {named}"


@dataclass(frozen=True)
class _StreamAction:
    name: str
    decl: StreamDecl
    binding: dict[str, str]  # stream variable -> object (real or optimistic)
    domain: tuple[Atom, ...]
    certified: tuple[Atom, ...]
    outputs: tuple[str, ...]  # optimistic output objects


@dataclass
class Problem:
    """Initial facts over typed objects, the continuous values of objects, and a goal."""

    init: set[Atom]
    objects: dict[str, str]
    values: dict[str, Any]
    goal: tuple[Literal, ...]


@dataclass
class TampResult:
    plan: list[GroundAction] | None
    reason: str
    values: dict[str, Any]
    planning_time: float
    iterations: int
    stream_calls: dict[str, int] = field(default_factory=dict)
    stream_failures: dict[str, int] = field(default_factory=dict)
    search_time: float = 0.0

    @property
    def solved(self) -> bool:
        return self.plan is not None


@dataclass(frozen=True)
class FocusedSettings:
    """How the focused loop searches and samples (planner.yaml's `search`: svip.planning.tamp
    builds these)."""

    max_depth: int = 3  # how many optimistic stream levels may feed each other
    stream_cost: float = 0.01  # the cost of one stream action before effort
    effort_weight: float = 1.0  # scales the effort
    algorithm: str = "astar"  # the skeleton search (svip.strips.search.solve)
    heuristic: str = "ff"
    weight: float = 2.0
    max_generator_failures: int = 20  # a generator on the same inputs is dropped after these
    compile_streams: bool = False  # stream actions in the search, not retraced after it
    # A test that failed `generalize_after` times with the same values of these variables
    # (and others varying) is assumed to fail for them: e.g. SafeBiOp against an obstacle
    # at a pose that blocks every sampled start configuration.
    generalize: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    generalize_after: int = 3
    generalize_after_of: Mapping[str, int] = field(default_factory=dict)  # per test, else above
    # Tests whose generalized failure stands only while no binding with the same key passed:
    # an arm that reached one placement a stream sampled on the table may reach others there.
    generalize_unless_passed: frozenset[str] = frozenset()
    # A search with instances disabled (FocusedRun.disabled) gives up after this many expanded
    # states (proving that no plan exists without new samples can take long; asking for them is
    # cheaper).
    disabled_max_expanded: int = 500
    # Cheap tests evaluated on every binding of real objects as soon as their domain holds
    # (PDDLStream's eager streams): no skeleton relies on what real values already answer.
    eager_tests: tuple[str, ...] = ()
    expensive: frozenset[str] = frozenset()  # generators bound last (motion planning)
    batch: Mapping[str, int] = field(default_factory=dict)  # outputs per binding (default 1)
    # A skeleton found while generators are disabled may go around a generator that gave
    # nothing (a peg whose sampled grasp had no IK where it lies, handed to the other arm
    # and back over the table) where one new sample would do: after a binding that failed
    # at a generator, a skeleton longer than the shortest found with every generator
    # enabled is passed over, and the generators sample again, at most this often per
    # solve. (After a failed test, e.g. an obstacle in the skill's way, the detour is what
    # is needed.)
    max_detours: int = 0

    def __post_init__(self) -> None:  # copies: a caller's later changes do not reach them
        object.__setattr__(self, "generalize", dict(self.generalize))
        object.__setattr__(self, "generalize_after_of", dict(self.generalize_after_of))
        object.__setattr__(
            self, "generalize_unless_passed", frozenset(self.generalize_unless_passed)
        )
        object.__setattr__(self, "eager_tests", tuple(self.eager_tests))
        object.__setattr__(self, "expensive", frozenset(self.expensive))
        object.__setattr__(self, "batch", dict(self.batch))


@dataclass
class FocusedRun:
    """The state of one FocusedPlanner.solve, made afresh by each: what it has learned (facts,
    objects and their values, stream instances) and what its iterations pass to each other."""

    deadline: Deadline  # of the whole solve: every stream call and search runs within it
    facts: set[Atom]
    objects: dict[str, str]
    values: dict[str, Any]
    instances: dict[tuple[str, tuple[str, ...]], StreamInstance] = field(default_factory=dict)
    counter: Iterator[int] = field(default_factory=itertools.count)  # optimistic objects' names
    failed_on: dict[tuple, int] = field(default_factory=dict)  # generalization key -> failures
    origin: dict[str, str] = field(default_factory=dict)  # object -> the stream that produced it
    # object -> the inputs of the stream instance that produced it (a placement's object, region)
    source: dict[str, tuple[str, ...]] = field(default_factory=dict)
    passed_on: set[tuple] = field(default_factory=set)  # generalization keys a test passed for
    generalized: int = 0  # how many keys reached their generalization so far
    # Generator instances called since the last search without a plan: they get no new
    # optimistic outputs until then (PDDLStream's focused algorithm disables them likewise),
    # so the skeletons use the values they produced before asking for more.
    disabled: set[tuple[str, tuple[str, ...]]] = field(default_factory=set)
    generator_failed: bool = False  # the last binding failed at a generator
    last_failed: str = ""  # the stream instance the last binding failed at


def _substitute(atom: Atom, binding: dict[str, str]) -> Atom:
    return (atom[0], *(binding.get(t, t) for t in atom[1:]))


class _FactIndex:
    def __init__(self, facts: Iterable[Atom]) -> None:
        self.by_predicate: dict[str, list[Atom]] = defaultdict(list)
        self.all: set[Atom] = set()
        for f in facts:
            self.add(f)

    def add(self, fact: Atom) -> bool:
        if fact in self.all:
            return False
        self.all.add(fact)
        self.by_predicate[fact[0]].append(fact)
        return True


def _bindings(pattern: Sequence[Atom], index: _FactIndex) -> Iterator[dict[str, str]]:
    """Every binding of the variables of `pattern` (a conjunction) to facts of `index`."""
    pattern = sorted(pattern, key=lambda a: len(index.by_predicate.get(a[0], ())))

    def extend(k: int, binding: dict[str, str]) -> Iterator[dict[str, str]]:
        if k == len(pattern):
            yield dict(binding)
            return
        atom = pattern[k]
        for fact in index.by_predicate.get(atom[0], ()):
            if len(fact) != len(atom):
                continue
            new = dict(binding)
            ok = True
            for term, value in zip(atom[1:], fact[1:], strict=True):
                if is_variable(term):
                    if new.setdefault(term, value) != value:
                        ok = False
                        break
                elif term != value:
                    ok = False
                    break
            if ok:
                yield from extend(k + 1, new)

    yield from extend(0, {})


class FocusedPlanner:
    """Plans over a DomainModel whose streams are implemented by `streams` (name -> callable),
    as `settings` say. It holds only these (and `trace`): each solve keeps its state in a
    FocusedRun of its own."""

    def __init__(
        self,
        domain: DomainModel,
        streams: dict[str, StreamFn],
        settings: FocusedSettings | None = None,
        trace: Callable[[str], None] | None = None,
    ) -> None:
        missing = [s.name for s in domain.streams if s.name not in streams]
        if missing:
            raise ValueError(f"no implementation for streams {missing}")
        self.domain = domain
        self.streams = streams
        self.settings = settings or FocusedSettings()
        self.decls = {s.name: s for s in domain.streams}
        self.types = {s.name: stream_variable_types(s, domain) for s in domain.streams}
        eager = self.settings.eager_tests
        unknown = [t for t in eager if t not in self.decls or not self.decls[t].is_test]
        if unknown:
            raise ValueError(f"eager_tests: {unknown} are not test streams of the domain")
        self.derived = {ax.head[0] for ax in domain.axioms}
        self.trace = trace or (lambda _text: None)

    # -- the loop ---------------------------------------------------------------------------
    def solve(
        self, problem: Problem, time_limit: float = 30.0, deadline: Deadline | None = None
    ) -> TampResult:
        """A plan for `problem` within `time_limit` seconds, or by `deadline` when given (the
        caller's, which its streams run to as well). The deadline is checked before each search,
        each stream evaluated and each further output of a batch: what runs past it is at most
        one stream call, and each stream is to cap its own work by what is left."""
        t0 = time.perf_counter()
        settings = self.settings
        deadline = deadline if deadline is not None else Deadline.after(time_limit)
        time_limit = deadline.left()
        run = FocusedRun(
            deadline=deadline,
            facts=set(problem.init),
            objects={**self.domain.constants, **problem.objects},
            values=dict(problem.values),
        )
        facts, objects, values, instances = run.facts, run.objects, run.values, run.instances
        iterations = 0
        search_time = 0.0
        depth = 1
        result: TampResult | None = None
        shortest: int | None = None  # actions of the shortest skeleton with nothing disabled
        shortest_at = 0  # run.generalized when it was found: a skeleton a generalized failure
        # has ruled out since (the right arm dropping into a bin it reaches nowhere) is no
        # measure of a detour
        detours = 0
        while not deadline.passed():
            iterations += 1
            self._evaluate_eager(run)
            if deadline.passed():
                break
            stream_actions, optimistic_objects = self._optimistic(run, depth)
            if settings.compile_streams:
                init = frozenset(facts)
                actions = self.domain.actions + tuple(
                    self._schema(a, instances) for a in stream_actions
                )
            else:  # optimistic facts in the initial state; the stream plan is retraced
                init = frozenset(facts) | {f for a in stream_actions for f in a.certified}
                actions = self.domain.actions
            task = PlanningTask(
                init=init,
                goal=problem.goal,
                actions=actions,
                objects={**objects, **optimistic_objects},
                types=self.domain.types,
                axioms=self.domain.axioms,
            )
            found = solve(
                task,
                time_limit=max(0.05, deadline.left()),
                max_expanded=settings.disabled_max_expanded if run.disabled else None,
                algorithm=settings.algorithm,
                heuristic=settings.heuristic,
                weight=settings.weight,
            )
            search_time += found.time_s
            self.trace(
                f"iteration {iterations} depth {depth}: {len(stream_actions)} stream instances, "
                f"{found.n_ground_actions} ground actions, {found.expanded} expanded, "
                f"search {found.time_s:.2f} s: "
                + (
                    describe(
                        [a for a in found.plan if not a.name.startswith(STREAM_PREFIX)]
                    ).__str__()
                    if found.plan
                    else found.reason
                )
            )
            if found.plan is None:
                if run.disabled and found.status != "timeout":
                    run.disabled.clear()  # let the generators already called sample again
                    continue
                if found.status == "timeout" or depth >= settings.max_depth:
                    result = TampResult(
                        None,
                        f"no plan ({found.reason}; depth {depth}{_failing(instances)})",
                        values,
                        time.perf_counter() - t0,
                        iterations,
                        search_time=search_time,
                    )
                    break
                depth += 1
                continue
            length = sum(not a.name.startswith(STREAM_PREFIX) for a in found.plan)
            if run.generalized != shortest_at:
                shortest, shortest_at = None, run.generalized
            if not run.disabled:
                shortest = length if shortest is None else min(shortest, length)
            elif (
                run.generator_failed
                and shortest is not None
                and length > shortest
                and detours < settings.max_detours
            ):
                detours += 1
                self.trace(f"  a detour ({length} > {shortest} actions): sampling again")
                run.disabled.clear()
                continue
            by_name = {a.name: a for a in stream_actions}
            if settings.compile_streams:
                used = [by_name[step.name] for step in found.plan if step.name in by_name]
            else:
                used = self._retrace(found.plan, facts, stream_actions, instances)
            mapping = self._bind(run, used)
            if mapping is None:
                self.trace(f"  binding failed at {run.last_failed}")
                continue
            plan = [
                self._bound_action(step, mapping) for step in found.plan if step.name not in by_name
            ]
            check = PlanningTask(
                frozenset(facts),
                problem.goal,
                self.domain.actions,
                objects,
                self.domain.types,
                self.domain.axioms,
            )
            valid, _why = validate_plan(check, plan)
            if valid:
                result = TampResult(
                    plan,
                    "solved",
                    values,
                    time.perf_counter() - t0,
                    iterations,
                    search_time=search_time,
                )
                break
            # the bound plan does not hold with the real facts: keep what was learned, search again
        if result is None:
            result = TampResult(
                None,
                f"no plan: time limit of {time_limit:.1f} s reached",
                values,
                time.perf_counter() - t0,
                iterations,
                search_time=search_time,
            )
        for inst in instances.values():
            name = inst.decl.name
            result.stream_calls[name] = result.stream_calls.get(name, 0) + inst.calls
            result.stream_failures[name] = result.stream_failures.get(name, 0) + inst.failures
        return result

    # -- optimistic instantiation -----------------------------------------------------------
    def _optimistic(self, run: FocusedRun, depth: int):
        instances = run.instances
        index = _FactIndex(run.facts)
        optimistic_objects: dict[str, str] = {}
        actions: list[_StreamAction] = []
        seen: set[tuple[str, tuple[str, ...]]] = set()
        for _level in range(depth):
            new_facts: list[Atom] = []
            for decl in self.decls.values():
                for binding in list(_bindings(decl.domain, index)):
                    inputs = tuple(binding[v] for v in decl.inputs)
                    key = (decl.name, inputs)
                    if key in seen:
                        continue
                    seen.add(key)
                    if self._generalized_failure(run, decl, binding):
                        continue
                    real = not any(i.startswith(OPTIMISTIC) for i in inputs)
                    inst = instances.get(key) if real else None
                    if inst is not None and (inst.exhausted or inst.result is not None):
                        continue  # a test already answered (true facts are known) / no more samples
                    if real and key in run.disabled:
                        continue  # called since the last reset: its real outputs stand for it
                    outputs = []
                    for var in decl.outputs:
                        name = f"{OPTIMISTIC}{var.lstrip('?')}{next(run.counter)}"
                        optimistic_objects[name] = self.types[decl.name][var]
                        run.origin[name] = decl.name
                        run.source[name] = inputs
                        binding[var] = name
                        outputs.append(name)
                    certified = tuple(_substitute(a, binding) for a in decl.certified)
                    if real and decl.is_test and all(c in index.all for c in certified):
                        continue
                    action = _StreamAction(
                        f"{STREAM_PREFIX}{decl.name}:{len(actions)}",
                        decl,
                        binding,
                        tuple(_substitute(a, binding) for a in decl.domain),
                        certified,
                        tuple(outputs),
                    )
                    actions.append(action)
                    new_facts.extend(certified)
            added = [f for f in new_facts if index.add(f)]
            if not added:
                break
        return actions, optimistic_objects

    def _generalization_key(
        self, run: FocusedRun, decl: StreamDecl, binding: dict[str, str]
    ) -> tuple | None:
        """The values a generalized failure is keyed on: each named variable's object; '?x:S'
        restricts the generalization to objects ?x that stream S produced (None otherwise);
        '?x@S' too, keyed on the inputs S was called with (every placement sampled for the same
        object and region stands for the others)."""
        variables = self.settings.generalize.get(decl.name)
        if not variables:
            return None
        key: list[Any] = [decl.name]
        for v in variables:
            by_inputs = "@" in v
            name, _, origin = v.partition("@" if by_inputs else ":")
            obj = binding.get(name)
            if origin:
                if run.origin.get(obj or "") != origin:
                    return None
                if by_inputs:
                    key.append((origin, run.source.get(obj or "")))
                continue
            key.append(obj)
        return tuple(key)

    def _generalized_failure(
        self, run: FocusedRun, decl: StreamDecl, binding: dict[str, str]
    ) -> bool:
        key = self._generalization_key(run, decl, binding)
        settings = self.settings
        after = settings.generalize_after_of.get(decl.name, settings.generalize_after)
        if key is None or run.failed_on.get(key, 0) < after:
            return False
        return decl.name not in settings.generalize_unless_passed or key not in run.passed_on

    def _schema(self, action: _StreamAction, instances) -> ActionSchema:
        inputs = tuple(action.binding[v] for v in action.decl.inputs)
        inst = instances.get((action.decl.name, inputs))
        effort = inst.effort if inst is not None else 0.0
        return ActionSchema(
            action.name,
            (),
            tuple(Literal(a) for a in action.domain),
            action.certified,
            (),
            cost=self.settings.stream_cost * (1.0 + self.settings.effort_weight * effort),
        )

    # -- retracing the stream plan of a skeleton ---------------------------------------------
    def _retrace(self, plan, known, stream_actions, instances) -> list[_StreamAction]:
        """The optimistic stream instances a skeleton relies on, in an order that evaluates
        every instance after the ones producing its inputs (cheapest producer per fact)."""
        order = {a.name: k for k, a in enumerate(stream_actions)}
        producer: dict[Atom, _StreamAction] = {}
        for action in sorted(stream_actions, key=lambda a: self._rank(a, instances, order)):
            for fact in action.certified:
                producer.setdefault(fact, action)
        static = set(known) | {f for a in stream_actions for f in a.certified}
        needed = self._needed_facts(plan, static)
        chosen: dict[str, _StreamAction] = {}
        stack = [f for f in needed if f not in known]
        while stack:
            fact = stack.pop()
            action = producer.get(fact)
            if action is None or action.name in chosen:
                continue
            chosen[action.name] = action
            stack.extend(d for d in action.domain if d not in known)
        return sorted(chosen.values(), key=lambda a: order[a.name])

    def _rank(self, action: _StreamAction, instances, order) -> tuple:
        inputs = tuple(action.binding[v] for v in action.decl.inputs)
        inst = instances.get((action.decl.name, inputs))
        return (inst.effort if inst is not None else 0.0, order[action.name])

    def _needed_facts(self, plan: Sequence[GroundAction], static: set[Atom]) -> set[Atom]:
        """The non-fluent facts (stream-certified or given) each step's precondition uses,
        derived predicates followed down to what supports them in that step's state."""
        fluent_preds = {atom[0] for a in self.domain.actions for atom in (*a.add, *a.delete)}
        state = {f for f in static if f[0] in fluent_preds} | set()
        static_facts = {f for f in static if f[0] not in fluent_preds}
        needed: set[Atom] = set()
        for step in plan:
            schema = self.domain.action(step.name)
            binding = dict(zip((p for p, _ in schema.parameters), step.args, strict=True))
            world = _FactIndex(state | static_facts)
            for literal in schema.precondition:
                atom = _substitute(literal.atom, binding)
                if atom[0] in self.derived:
                    needed |= self._support(atom, literal.positive, world, depth=0)
                elif literal.positive and atom[0] not in fluent_preds:
                    needed.add(atom)
            state = (state - step.delete) | step.add
        return needed

    def _holds(self, atom: Atom, world: _FactIndex, depth: int) -> bool:
        if atom[0] not in self.derived:
            return atom in world.all
        return bool(self._support(atom, True, world, depth + 1, probe=True))

    def _support(self, atom, positive, world: _FactIndex, depth: int, probe=False) -> set[Atom]:
        """Facts that make derived `atom` true (positive) or keep it false (not positive)."""
        if depth > 4:
            return set()
        out: set[Atom] = set()
        for ax in self.domain.axioms:
            if ax.head[0] != atom[0]:
                continue
            head = dict(zip(ax.head[1:], atom[1:], strict=True))
            body = [(_substitute(b.atom, head), b.positive) for b in ax.body]
            pos = [a for a, p in body if p and a[0] not in self.derived]
            for binding in _bindings(pos, world) if pos else [{}]:
                ground = [(_substitute(a, binding), p) for a, p in body]
                fired = all(self._holds(a, world, depth) == p for a, p in ground)
                if positive and fired:
                    found = {a for a, p in ground if p and a[0] not in self.derived}
                    for a, p in ground:
                        if a[0] in self.derived:
                            found |= self._support(a, p, world, depth + 1)
                    return found or {("__true__",)} if probe else found
                if not positive:
                    # the rule must not fire: its negated facts that are present block it
                    for a, p in ground:
                        if not p and a[0] not in self.derived and a in world.all:
                            out.add(a)
        return out

    # -- binding ----------------------------------------------------------------------------
    def _bind(self, run: FocusedRun, used) -> dict[str, str] | None:
        """Evaluate the stream actions of a skeleton in order; the optimistic -> real mapping,
        or None when one failed (its effort grew) or time ran out."""
        mapping: dict[str, str] = {}
        run.last_failed = "the time limit"
        run.generator_failed = False
        for action in self._binding_order(used):
            if run.deadline.passed():
                return None
            decl = action.decl
            inputs = tuple(mapping.get(action.binding[v], action.binding[v]) for v in decl.inputs)
            run.last_failed = format_atom((decl.name, *inputs))
            if any(i.startswith(OPTIMISTIC) for i in inputs):
                return None
            key = (decl.name, inputs)
            inst = run.instances.setdefault(key, StreamInstance(decl, inputs))
            args = [run.values.get(i, i) for i in inputs]
            binding = dict(zip(decl.inputs, inputs, strict=True))
            if decl.is_test:
                if not self._run_test(run, inst, binding):
                    return None
                continue
            outputs = self._next_output(inst, args)
            run.disabled.add(key)
            if outputs is None:
                run.generator_failed = True
                return None
            bound = self._add_outputs(run, decl, binding, outputs)
            for placeholder, var in zip(action.outputs, decl.outputs, strict=True):
                mapping[placeholder] = bound[var]
            # a batched generator's further outputs join the known values (eager tests answer
            # for them; the next skeleton may use them instead of asking for more)
            for _ in range(self.settings.batch.get(decl.name, 1) - 1):
                if run.deadline.passed():  # the skeleton is bound; more samples can wait
                    break
                more = None if inst.exhausted else self._next_output(inst, args)
                if more is None:
                    break
                self._add_outputs(run, decl, binding, more)
        return mapping

    def _add_outputs(self, run: FocusedRun, decl, binding, outputs) -> dict[str, str]:
        """New real objects for a generator's output values, and the facts it certifies."""
        bound = dict(binding)
        for var, value in zip(decl.outputs, outputs, strict=True):
            name = f"{var.lstrip('?')}{len(run.values)}"
            run.values[name] = value
            run.origin[name] = decl.name
            run.source[name] = tuple(binding[v] for v in decl.inputs)
            run.objects[name] = self.types[decl.name][var]
            bound[var] = name
        for atom in decl.certified:
            run.facts.add(_substitute(atom, bound))
        return bound

    def _binding_order(self, used: Sequence[_StreamAction]) -> list[_StreamAction]:
        """The skeleton's stream actions in an order that respects their inputs and fails
        cheaply: a test as soon as its inputs are bound, then the cheaper generators, the
        `expensive` ones (motion planning) once nothing else is ready."""
        produced_by = {o: a.name for a in used for o in a.outputs}
        needs = {
            a.name: {
                produced_by[a.binding[v]] for v in a.decl.inputs if a.binding[v] in produced_by
            }
            for a in used
        }
        done: set[str] = set()
        order: list[_StreamAction] = []
        pending = list(used)
        while pending:
            ready = [a for a in pending if needs[a.name] <= done]
            if not ready:  # a cycle cannot happen in a retraced skeleton; keep the given order
                order += pending
                break
            ready.sort(key=lambda a: (not a.decl.is_test, a.decl.name in self.settings.expensive))
            order.append(ready[0])
            done.add(ready[0].name)
            pending.remove(ready[0])
        return order

    def _run_test(self, run: FocusedRun, inst: StreamInstance, binding: dict[str, str]) -> bool:
        """A test's answer (evaluated once); its certified facts join the run's facts when true,
        and a failure counts towards its generalization."""
        decl = inst.decl
        values = run.values
        if inst.result is None:
            inst.calls += 1
            inst.result = bool(self.streams[decl.name](*(values.get(i, i) for i in inst.inputs)))
            key = self._generalization_key(run, decl, binding)
            if not inst.result:
                inst.failures += 1
                if key is not None:
                    run.failed_on[key] = run.failed_on.get(key, 0) + 1
                    run.generalized += self._generalized_failure(run, decl, binding) and (
                        run.failed_on[key]
                        == self.settings.generalize_after_of.get(
                            decl.name, self.settings.generalize_after
                        )
                    )
            elif key is not None:
                run.passed_on.add(key)
        if inst.result:
            for atom in decl.certified:
                run.facts.add(_substitute(atom, binding))
        return inst.result

    def _evaluate_eager(self, run: FocusedRun) -> None:
        """Every eager test on real objects whose domain holds and that has no answer yet."""
        instances = run.instances
        index = _FactIndex(run.facts)
        for name in self.settings.eager_tests:
            decl = self.decls[name]
            for binding in list(_bindings(decl.domain, index)):
                inputs = tuple(binding[v] for v in decl.inputs)
                inst = instances.get((name, inputs))
                if inst is not None and inst.result is not None:
                    continue
                if run.deadline.passed():
                    return
                inst = instances.setdefault((name, inputs), StreamInstance(decl, inputs))
                self._run_test(run, inst, binding)

    def _next_output(self, inst: StreamInstance, args: list[Any]) -> tuple[Any, ...] | None:
        if inst.exhausted:
            return None
        if inst._iterator is None:
            produced = self.streams[inst.decl.name](*args)
            produced = produced if produced is not None else ()
            if isinstance(produced, Sized):  # a finite answer: exhausted once all is taken
                inst._remaining = len(produced)
            inst._iterator = iter(produced)
        inst.calls += 1
        if inst._remaining is not None:
            inst._remaining -= 1
            if inst._remaining <= 0:
                inst.exhausted = True
        try:
            out = next(inst._iterator)
        except StopIteration:
            inst.exhausted = True
            inst.failures += 1
            return None
        if out is None:  # this attempt failed; the generator may succeed on a later call
            inst.failures += 1
            if inst.failures >= self.settings.max_generator_failures:
                inst.exhausted = True
            return None
        out = tuple(out)
        if len(out) != len(inst.decl.outputs):
            raise ValueError(
                f"stream {inst.decl.name} yielded {len(out)} values, declares {inst.decl.outputs}"
            )
        return out

    @staticmethod
    def _bound_action(step: GroundAction, mapping: dict[str, str]) -> GroundAction:
        def sub(atoms: frozenset[Atom]) -> frozenset[Atom]:
            return frozenset(_substitute(a, mapping) for a in atoms)

        return GroundAction(
            step.name,
            tuple(mapping.get(a, a) for a in step.args),
            sub(step.pre),
            sub(step.pre_neg),
            sub(step.add),
            sub(step.delete),
            step.cost,
        )


def describe(plan: Sequence[GroundAction]) -> list[str]:
    return [format_atom((a.name, *a.args)) for a in plan]
