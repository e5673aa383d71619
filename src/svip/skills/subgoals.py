"""Sub-goals a scene graph monitor can watch: PDDL literals over Pr(G), checked on a graph.

A sub-goal is a conjunction of literals in the PDDL syntax of the skills' domain, restricted
to the predicates a scene graph grounds (Pr(G)): AtConf h, AtGrasp h o, AtPose o, On o r,
In r o, Contact o1 o2, HandEmpty h. The continuous argument of AtConf / AtGrasp / AtPose
(q, g, p) may be left out or given as a variable; it then matches any value:

    (AtGrasp right peg)
    (and (Contact peg socket) (not (AtPose socket)))
    (and (HandEmpty left) (On peg table))

A learned skill's DoneBiOp is observable too, where the monitor knows the skill's effect
(svip.skills.effects): `(DoneBiOp insert)`, alone or with Pr(G) literals, holds while the
effect is observed.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from svip.scene_graph.graph import SceneGraph
from svip.skills.operators import PREDICATES
from svip.skills.pddl import conjunction, parse_sexpr
from svip.skills.predicates import KIND_TYPES, graph_satisfies
from svip.strips.task import Literal, is_variable

# The predicates Pr(G) grounds, and the PDDL types of continuous values.
OBSERVABLE = ("AtConf", "AtGrasp", "AtPose", "On", "In", "Contact", "HandEmpty")
CONTINUOUS_TYPES = frozenset({"conf", "grasp", "pose"})
SYMMETRIC = frozenset({"Contact"})  # Pr(G) writes Contact with its objects in sorted order
DONE = "DoneBiOp"  # a learned skill's effect, observed by its effect watch (not in Pr(G))


@dataclass(frozen=True)
class Subgoal:
    """A parsed sub-goal: literals whose continuous arguments are variables (match anything)."""

    text: str
    literals: tuple[Literal, ...]
    done: tuple[Literal, ...] = ()  # (DoneBiOp skill) literals

    def holds(
        self,
        graph: SceneGraph,
        containers: frozenset[str] = frozenset(),
        observed: frozenset[str] = frozenset(),
    ) -> bool:
        """On the graph, with `observed` the skills whose effect is observed now."""
        if any((lit.atom[1] in observed) != lit.positive for lit in self.done):
            return False
        return graph_satisfies(graph, self.literals, containers)


def graph_entities(graph: SceneGraph) -> dict[str, str]:
    """Node name -> PDDL type (gripper, obj, region) of a scene graph's nodes."""
    return {n.name: KIND_TYPES[n.kind] for n in graph.nodes}


def known_entities(
    grippers: Iterable[str], regions: Iterable[str], objects: Iterable[str]
) -> dict[str, str]:
    """Name -> PDDL type of the entities a monitor knows before it has seen them."""
    out = {name: "region" for name in regions}
    out.update(dict.fromkeys(objects, "obj"))
    out.update(dict.fromkeys(grippers, "gripper"))
    return out


def _ground(lit: Literal, entities: Mapping[str, str]) -> Literal:
    name, args = lit.atom[0], list(lit.atom[1:])
    if name not in OBSERVABLE:
        raise ValueError(
            f"sub-goal: unknown predicate '{name}' (a scene graph has {', '.join(OBSERVABLE)})"
        )
    signature = PREDICATES[name]
    discrete = [(v, t) for v, t in signature if t not in CONTINUOUS_TYPES]
    if len(args) == len(discrete) < len(signature):
        args = [*args, *(v for v, t in signature if t in CONTINUOUS_TYPES)]
    if len(args) != len(signature):
        counts = sorted({len(discrete), len(signature)})
        wanted = " or ".join(str(c) for c in counts)
        raise ValueError(f"sub-goal: {name} takes {wanted} arguments, got {len(lit.atom) - 1}")
    for term, (_, wanted_type) in zip(args, signature, strict=True):
        if wanted_type in CONTINUOUS_TYPES:
            if not is_variable(term):
                raise ValueError(
                    f"sub-goal: the {wanted_type} argument of {name} must be a variable "
                    f"(like ?x) or left out, got '{term}'"
                )
            continue
        if is_variable(term):
            raise ValueError(f"sub-goal: {name} needs a named {wanted_type}, not a variable")
        have = entities.get(term)
        if have is None:
            raise ValueError(f"sub-goal: unknown object '{term}' (known: {', '.join(entities)})")
        if have != wanted_type:
            raise ValueError(f"sub-goal: '{term}' is a {have}, {name} wants a {wanted_type}")
    if name in SYMMETRIC:
        args = sorted(args)
    return Literal((name, *args), lit.positive)


def _skill_literal(lit: Literal, skills: frozenset[str]) -> Literal:
    args = lit.atom[1:]
    if len(args) != 1:
        raise ValueError(f"sub-goal: {DONE} takes 1 argument (a skill), got {len(args)}")
    if not skills:
        raise ValueError(f"sub-goal: {DONE} needs a skill effect, and none is loaded")
    if args[0] not in skills:
        known = ", ".join(sorted(skills))
        raise ValueError(f"sub-goal: no effect of skill '{args[0]}' is known (known: {known})")
    return lit


def parse_subgoal(text: str, entities: Mapping[str, str], skills: Iterable[str] = ()) -> Subgoal:
    """Parse and check a sub-goal against the known entities (name -> PDDL type) and the
    skills whose effects are watched (for DoneBiOp).

    Raises ValueError (PddlSyntaxError for bad syntax) naming what is wrong.
    """
    if not isinstance(text, str) or not text.strip():
        raise ValueError("sub-goal: empty condition")
    literals = conjunction(parse_sexpr(text), "sub-goal")
    if not literals:
        raise ValueError("sub-goal: empty conjunction")
    known = frozenset(skills)
    done = tuple(_skill_literal(lit, known) for lit in literals if lit.atom[0] == DONE)
    rest = tuple(_ground(lit, entities) for lit in literals if lit.atom[0] != DONE)
    return Subgoal(text.strip(), rest, done)
