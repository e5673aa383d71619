"""Pr(G): a scene graph as a set of grounded atoms, with symbols for its continuous values.

Edge -> atoms (the PDDL domain writes every resting pose in the world frame):
  AtConf(rho0, h) q       (AtConf h q_h)
  AtGrasp(h, o) g         (AtGrasp h o g_h_o)
  AtPose(rho0, o) p       (AtPose o p_o) (On o rho0)
  AtRelativePose(rho, o)  (AtPose o p_o) (On o rho), and (In rho o) when rho is a container;
                          p_o stands for the world pose (rho's frame composed with the edge's)
  Contact(o1, o2)         (Contact o1 o2)
  a gripper without AtGrasp: (HandEmpty h)
Symbols are <prefix><q|g|p>_<names><suffix>: prefix '?' makes lifted variables for operators,
a suffix such as '_0' names the values of a problem's initial state.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from svip.scene_graph.graph import (
    AT_CONF,
    AT_GRASP,
    AT_POSE,
    AT_RELATIVE_POSE,
    CONTACT,
    Edge,
    SceneGraph,
)
from svip.scene_graph.poses import compose, make_pose
from svip.strips.task import Atom, Literal

PDDL_NAME = re.compile(r"^[a-zA-Z][a-zA-Z0-9_-]*$")
KIND_TYPES = {"gripper": "gripper", "object": "obj", "region": "region"}


def check_name(name: str, what: str) -> str:
    if not PDDL_NAME.match(name):
        raise ValueError(
            f"{what} '{name}' is not a valid PDDL name (a letter, then letters, digits, '-' or '_')"
        )
    return name


@dataclass(frozen=True)
class GroundedGraph:
    """Pr(G): atoms, and symbol -> (PDDL type, value) for every continuous symbol."""

    atoms: frozenset[Atom]
    values: dict[str, tuple[str, np.ndarray]]
    entities: dict[str, str]  # node name -> PDDL type


@dataclass(frozen=True)
class Symbols:
    """How continuous values are named."""

    prefix: str = ""
    suffix: str = ""

    def conf(self, h: str) -> str:
        return f"{self.prefix}q_{h}{self.suffix}"

    def grasp(self, h: str, o: str) -> str:
        return f"{self.prefix}g_{h}_{o}{self.suffix}"

    def pose(self, o: str) -> str:
        return f"{self.prefix}p_{o}{self.suffix}"


SymbolFor = Callable[[Edge, str, np.ndarray], str]


def _world_pose(graph: SceneGraph, edge: Edge) -> np.ndarray:
    if edge.predicate == AT_POSE:
        return edge.pose
    region = graph.node(edge.parent).position
    origin = make_pose(region if region is not None else np.zeros(3))
    return compose(origin, edge.pose)


def edge_value(graph: SceneGraph, edge: Edge) -> tuple[str, np.ndarray] | None:
    """(PDDL type, value) of an edge's continuous symbol; None for Contact."""
    if edge.predicate == AT_CONF:
        return "conf", edge.configuration
    if edge.predicate == AT_GRASP:
        return "grasp", edge.pose
    if edge.predicate in (AT_POSE, AT_RELATIVE_POSE):
        return "pose", _world_pose(graph, edge)
    return None


def default_symbol(symbols: Symbols) -> SymbolFor:
    def name(edge: Edge, kind: str, value: np.ndarray) -> str:
        if kind == "conf":
            return symbols.conf(edge.child)
        if kind == "grasp":
            return symbols.grasp(edge.parent, edge.child)
        return symbols.pose(edge.child)

    return name


def pr(
    graph: SceneGraph,
    symbols: Symbols | None = None,
    containers: frozenset[str] = frozenset(),
    symbol_for: SymbolFor | None = None,
) -> GroundedGraph:
    """Pr(G) with its continuous symbols (see the module docstring)."""
    name_of = symbol_for or default_symbol(symbols or Symbols())
    atoms: set[Atom] = set()
    values: dict[str, tuple[str, np.ndarray]] = {}
    entities = {check_name(n.name, f"{n.kind} name"): KIND_TYPES[n.kind] for n in graph.nodes}
    for edge in graph.edges:
        tv = edge_value(graph, edge)
        sym = name_of(edge, tv[0], tv[1]) if tv is not None else ""
        if tv is not None:
            values[sym] = tv
        if edge.predicate == AT_CONF:
            atoms.add(("AtConf", edge.child, sym))
        elif edge.predicate == AT_GRASP:
            atoms.add(("AtGrasp", edge.parent, edge.child, sym))
        elif edge.predicate in (AT_POSE, AT_RELATIVE_POSE):
            atoms |= {("AtPose", edge.child, sym), ("On", edge.child, edge.parent)}
            if edge.parent in containers:
                atoms.add(("In", edge.parent, edge.child))
        elif edge.predicate == CONTACT:
            atoms.add(("Contact", edge.parent, edge.child))
    for g in graph.nodes_of("gripper"):
        if graph.held_by(g.name) is None:
            atoms.add(("HandEmpty", g.name))
    return GroundedGraph(frozenset(atoms), values, entities)


def Pr(graph: SceneGraph, containers: frozenset[str] = frozenset()) -> frozenset[Atom]:
    """The paper's Pr(G): the grounded atoms of a scene graph."""
    return pr(graph, containers=containers).atoms


def graph_satisfies(
    graph: SceneGraph,
    literals: list[tuple[str, ...]] | tuple,
    containers: frozenset[str] = frozenset(),
) -> bool:
    """Whether a conjunction holds in a scene graph (for a sub-goal monitor).

    `literals` are atoms (predicate, args...) or svip.strips Literals; an argument starting
    with '?' matches anything (the continuous symbols of Pr(G) are named by the graph).
    """
    atoms = pr(graph, containers=containers).atoms
    for item in literals:
        lit_ = item if isinstance(item, Literal) else Literal(tuple(item))
        found = any(
            len(a) == len(lit_.atom)
            and all(t.startswith("?") or t == v for t, v in zip(lit_.atom, a, strict=True))
            for a in atoms
        )
        if found != lit_.positive:
            return False
    return True
