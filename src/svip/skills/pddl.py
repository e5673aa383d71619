"""PDDL text: the domain, PDDLStream-style stream declarations, problems from a scene graph, and
goal formulas. The domain and problems parse with the `pddl` package; stream files are read back
by `parse_streams`, and `streams_as_domain` writes each stream as an action so that `pddl` can
parse their :domain / :certified formulas as well.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from svip.files import write_text_atomic
from svip.scene_graph.graph import SceneGraph
from svip.skills.operators import (
    DomainModel,
    StreamDecl,
    check_domain,
    stream_variable_types,
)
from svip.skills.predicates import Symbols, check_name, pr
from svip.strips.task import Atom, Literal, PlanningTask, format_atom, is_variable

REQUIREMENTS = (
    ":strips",
    ":typing",
    ":negative-preconditions",
    ":derived-predicates",
    ":existential-preconditions",
)
INDENT = "  "


# -- s-expressions --------------------------------------------------------------------------------
class PddlSyntaxError(ValueError):
    pass


class UnknownObjectError(ValueError):
    """A goal names an object that is not in the scene (unknown, or no longer seen)."""


# The deepest nesting parse_sexpr reads: a goal is 3 deep, a domain's formulas about 8; far
# deeper text (a request of 3000 parentheses) is refused before a repr of it recurses too deep.
MAX_SEXPR_DEPTH = 64


def parse_sexpr(text: str) -> list:
    """Nested lists of names from PDDL-like text (';' comments); one top-level expression,
    nested at most MAX_SEXPR_DEPTH deep."""
    tokens: list[tuple[str, int]] = []
    i = 0
    while i < len(text):
        c = text[i]
        if c == ";":
            while i < len(text) and text[i] != "\n":
                i += 1
        elif c in "()":
            tokens.append((c, i))
            i += 1
        elif c.isspace():
            i += 1
        else:
            j = i
            while j < len(text) and not text[j].isspace() and text[j] not in "();":
                j += 1
            tokens.append((text[i:j], i))
            i = j
    stack: list[list] = [[]]
    for tok, pos in tokens:
        if tok == "(":
            if len(stack) > MAX_SEXPR_DEPTH:
                raise PddlSyntaxError(
                    f"nested deeper than {MAX_SEXPR_DEPTH} parentheses at character {pos}"
                )
            stack.append([])
        elif tok == ")":
            if len(stack) == 1:
                raise PddlSyntaxError(f"unbalanced ')' at character {pos}")
            done = stack.pop()
            stack[-1].append(done)
        else:
            stack[-1].append(tok)
    if len(stack) != 1:
        raise PddlSyntaxError("unbalanced '(': missing ')' at the end")
    if len(stack[0]) != 1 or not isinstance(stack[0][0], list):
        raise PddlSyntaxError("expected exactly one parenthesised expression")
    return stack[0][0]


def _literal_of(expr: list | str, where: str) -> Literal:
    if isinstance(expr, str) or not expr:
        raise PddlSyntaxError(f"{where}: expected an atom like (On peg pad1), got {expr!r}")
    if expr[0] == "not":
        if len(expr) != 2:
            raise PddlSyntaxError(f"{where}: (not ...) takes one atom")
        inner = _literal_of(expr[1], where)
        if not inner.positive:
            raise PddlSyntaxError(f"{where}: double negation")
        return Literal(inner.atom, False)
    if not all(isinstance(t, str) for t in expr):
        raise PddlSyntaxError(f"{where}: nested expression inside an atom: {expr!r}")
    return Literal(tuple(expr))


def conjunction(expr: list, where: str) -> tuple[Literal, ...]:
    """(and l1 l2 ...) or a single literal -> literals."""
    if expr and expr[0] == "and":
        return tuple(_literal_of(e, where) for e in expr[1:])
    return (_literal_of(expr, where),)


def parse_goal(
    goal: str | Iterable[Literal | Atom], domain: DomainModel, objects: dict[str, str]
) -> tuple[Literal, ...]:
    """A goal formula (text such as '(and (DoneBiOp insert) (On peg pad1))', or literals /
    atoms) checked against the domain's predicates and the known objects."""
    if isinstance(goal, str):
        lits = conjunction(parse_sexpr(goal), "goal")
    else:
        lits = tuple(g if isinstance(g, Literal) else Literal(tuple(g)) for g in goal)
    if not lits:
        raise ValueError("goal: empty conjunction")
    known = {**domain.constants, **objects}
    for x in lits:
        sig = domain.predicates.get(x.atom[0])
        if sig is None:
            raise ValueError(f"goal: unknown predicate '{x.atom[0]}'")
        if len(sig) != len(x.atom) - 1:
            raise ValueError(f"goal: {x.atom[0]} takes {len(sig)} arguments, got {len(x.atom) - 1}")
        for term, (_, wanted) in zip(x.atom[1:], sig, strict=True):
            if is_variable(term):
                raise ValueError(f"goal: variables are not allowed ({term})")
            if term not in known:
                raise UnknownObjectError(f"goal: unknown object '{term}'")
            if known[term] != wanted:
                raise ValueError(f"goal: '{term}' is a {known[term]}, {x.atom[0]} wants a {wanted}")
    return lits


# -- rendering ------------------------------------------------------------------------------------
def _typed_list(pairs: Iterable[tuple[str, str]]) -> str:
    return " ".join(f"{name} - {t}" for name, t in pairs)


def _formula(lits: Iterable[Literal | Atom]) -> str:
    parts = [str(x) if isinstance(x, Literal) else format_atom(x) for x in lits]
    if not parts:
        return "()"
    return parts[0] if len(parts) == 1 else f"(and {' '.join(parts)})"


def _effect(add: Iterable[Atom], delete: Iterable[Atom]) -> str:
    lits = [Literal(a) for a in add] + [Literal(a, False) for a in delete]
    return _formula(lits)


def _grouped_names(names: dict[str, str]) -> str:
    by_type: dict[str, list[str]] = {}
    for n, t in sorted(names.items()):
        by_type.setdefault(t, []).append(n)
    return " ".join(f"{' '.join(ns)} - {t}" for t, ns in sorted(by_type.items()))


def _domain_head(model: DomainModel, name: str, requirements: str) -> list[str]:
    """A domain's opening lines up to its actions: name, requirements, types, constants and
    predicates (the planner's domain and the streams' check domain share them)."""
    lines = [
        f"(define (domain {name})",
        f"{INDENT}(:requirements {requirements})",
        f"{INDENT}(:types {' '.join(model.types)})",
    ]
    if model.constants:
        lines.append(f"{INDENT}(:constants {_grouped_names(model.constants)})")
    lines.append(f"{INDENT}(:predicates")
    for pred, sig in model.predicates.items():
        lines.append(f"{INDENT * 2}({pred} {_typed_list(sig)})")
    lines.append(f"{INDENT})")
    return lines


def render_domain(model: DomainModel) -> str:
    check_domain(model)
    lines = _domain_head(model, model.name, " ".join(REQUIREMENTS))
    for ax in model.axioms:
        head_vars = set(ax.head[1:])
        head_types = dict(ax.parameters)
        head = f"({ax.head[0]} {_typed_list((v, head_types[v]) for v in ax.head[1:])})"
        existential = [(v, t) for v, t in ax.parameters if v not in head_vars]
        body = _formula(ax.body)
        if existential:
            body = f"(exists ({_typed_list(existential)}) {body})"
        lines.append(f"{INDENT}(:derived {head}\n{INDENT * 2}{body})")
    for a in model.actions:
        lines += [
            f"{INDENT}(:action {a.name}",
            f"{INDENT * 2}:parameters ({_typed_list(a.parameters)})",
            f"{INDENT * 2}:precondition {_formula(a.precondition)}",
            f"{INDENT * 2}:effect {_effect(a.add, a.delete)})",
        ]
    lines.append(")")
    return "\n".join(lines) + "\n"


def render_streams(model: DomainModel) -> str:
    check_domain(model)
    lines = [f"(define (stream {model.name})"]
    for s in model.streams:
        if s.description:
            lines.append(f"{INDENT}; {s.description}")
        lines += [
            f"{INDENT}(:stream {s.name}",
            f"{INDENT * 2}:inputs ({' '.join(s.inputs)})",
            f"{INDENT * 2}:domain {_formula(s.domain)}",
            f"{INDENT * 2}:outputs ({' '.join(s.outputs)})",
            f"{INDENT * 2}:certified {_formula(s.certified)})",
        ]
    lines.append(")")
    return "\n".join(lines) + "\n"


def streams_as_domain(model: DomainModel) -> str:
    """Each stream written as an action (inputs + outputs as typed parameters, :domain as
    precondition, :certified as effect), so a PDDL parser checks the streams' formulas."""
    lines = _domain_head(model, f"{model.name}-streams", ":strips :typing")
    for s in model.streams:
        types = stream_variable_types(s, model)
        params = [(v, types[v]) for v in (*s.inputs, *s.outputs)]
        lines += [
            f"{INDENT}(:action {s.name}",
            f"{INDENT * 2}:parameters ({_typed_list(params)})",
            f"{INDENT * 2}:precondition {_formula(s.domain)}",
            f"{INDENT * 2}:effect {_formula(s.certified)})",
        ]
    lines.append(")")
    return "\n".join(lines) + "\n"


def parse_streams(text: str) -> list[StreamDecl]:
    """Stream declarations read back from a stream file."""
    expr = parse_sexpr(text)
    if (
        len(expr) < 2
        or expr[0] != "define"
        or not (isinstance(expr[1], list) and expr[1][:1] == ["stream"])
    ):
        raise PddlSyntaxError("a stream file starts with (define (stream NAME) ...)")
    out = []
    for item in expr[2:]:
        if not isinstance(item, list) or item[:1] != [":stream"] or len(item) < 2:
            raise PddlSyntaxError(f"expected (:stream NAME ...), got {item!r}")
        name, fields = item[1], item[2:]
        if len(fields) % 2:
            raise PddlSyntaxError(f"stream {name}: keys and values do not pair up")
        kv = dict(zip(fields[::2], fields[1::2], strict=True))
        for key in (":inputs", ":domain", ":outputs", ":certified"):
            if key not in kv:
                raise PddlSyntaxError(f"stream {name}: missing {key}")

        def facts(e: list, where: str) -> tuple[Atom, ...]:
            if e == []:
                return ()
            return tuple(x.atom for x in conjunction(e, where))

        out.append(
            StreamDecl(
                name,
                tuple(kv[":inputs"]),
                facts(kv[":domain"], f"stream {name} :domain"),
                tuple(kv[":outputs"]),
                facts(kv[":certified"], f"stream {name} :certified"),
            )
        )
    return out


# -- problems -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ProblemModel:
    """A problem: objects beyond the domain's constants, initial atoms, goal, and the
    continuous value behind every symbol of the initial state."""

    name: str
    domain: str
    objects: dict[str, str]
    init: frozenset[Atom]
    goal: tuple[Literal, ...]
    values: dict[str, tuple[str, np.ndarray]]

    def task(self, model: DomainModel) -> PlanningTask:
        """The PlanningTask for the symbolic search."""
        return PlanningTask(
            self.init,
            self.goal,
            model.actions,
            {**model.constants, **self.objects},
            dict(model.types),
            model.axioms,
        )


def _graph_facts(g, entities: dict[str, str], containers: frozenset[str]) -> set[Atom]:
    """The static facts a scene graph's state gives: Conf, Grasp, Pose, Supported, Graspable,
    Stackable, Container, CanMove."""
    grippers = [n for n, t in entities.items() if t == "gripper"]
    objects = [n for n, t in entities.items() if t == "obj"]
    regions = [n for n, t in entities.items() if t == "region"]
    facts: set[Atom] = {("CanMove", h) for h in grippers}
    facts |= {("OtherArm", a, b) for a in grippers for b in grippers if a != b}
    facts |= {("Graspable", h, o) for h in grippers for o in objects}
    facts |= {("Stackable", o, r) for o in objects for r in regions}
    facts |= {("Container", r) for r in regions if r in containers}
    on = {a[1]: a[2] for a in g.atoms if a[0] == "On"}
    for a in g.atoms:
        if a[0] == "AtConf":
            facts.add(("Conf", a[1], a[2]))
        elif a[0] == "AtGrasp":
            facts.add(("Grasp", a[1], a[2], a[3]))
        elif a[0] == "AtPose":
            facts |= {("Pose", a[1], a[2]), ("Supported", a[1], a[2], on[a[1]])}
    return facts


def _skill_facts(model: DomainModel) -> set[Atom]:
    facts: set[Atom] = set()
    for s in model.skills:
        facts.add(("BiArms", s.name, *s.arms))
        a = model.action(s.name)
        for x in a.precondition:
            if x.atom[0] == "BiGrasp":
                facts.add(("BiObject", s.name, x.atom[2], x.atom[3]))
            elif x.atom[0] == "BiPose":
                facts.add(("BiPlaced", s.name, x.atom[2]))
    return facts


def problem_from_graph(
    graph: SceneGraph,
    model: DomainModel,
    goal: str | Iterable[Literal | Atom],
    name: str = "svip-problem",
    containers: frozenset[str] = frozenset(),
    extra_init: Iterable[Atom] = (),
    extra_objects: dict[str, str] | None = None,
) -> ProblemModel:
    """The initial state from a scene graph (Pr(G) with '_0' symbols plus the static facts it
    implies and the skills' role facts), and a goal."""
    check_name(name, "problem name")
    g = pr(graph, Symbols(suffix="_0"), containers)
    objects: dict[str, str] = {}
    for n, t in [
        *g.entities.items(),
        *((s, tv[0]) for s, tv in g.values.items()),
        *(extra_objects or {}).items(),
    ]:
        if n in model.constants:
            if model.constants[n] != t:
                raise ValueError(
                    f"'{n}' is a {t} in the scene but a {model.constants[n]} in the domain"
                )
            continue
        objects[check_name(n, "object name")] = t
    init = set(g.atoms) | _graph_facts(g, {**g.entities}, containers) | _skill_facts(model)
    init |= {tuple(a) for a in extra_init}
    known = {**model.constants, **objects}
    for atom in init:
        for term in atom[1:]:
            if term not in known:
                raise ValueError(f"initial state: unknown object '{term}' in {format_atom(atom)}")
    return ProblemModel(
        name, model.name, objects, frozenset(init), parse_goal(goal, model, objects), dict(g.values)
    )


def render_problem(problem: ProblemModel) -> str:
    lines = [f"(define (problem {problem.name})", f"{INDENT}(:domain {problem.domain})"]
    if problem.objects:
        lines.append(f"{INDENT}(:objects {_grouped_names(problem.objects)})")
    lines.append(f"{INDENT}(:init")
    lines += [f"{INDENT * 2}{format_atom(a)}" for a in sorted(problem.init)]
    lines.append(f"{INDENT})")
    lines.append(f"{INDENT}(:goal {_formula(problem.goal)})")
    lines.append(")")
    return "\n".join(lines) + "\n"


# -- files ----------------------------------------------------------------------------------------
def write_domain_files(model: DomainModel, folder: str | Path) -> tuple[Path, Path]:
    """domain.pddl and stream.pddl in `folder`."""
    folder = Path(folder)
    return (
        write_text_atomic(folder / "domain.pddl", render_domain(model)),
        write_text_atomic(folder / "stream.pddl", render_streams(model)),
    )
