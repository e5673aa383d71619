"""The scene graph G = {V, E, L} of the paper (Section II-A): gripper, region and object nodes;
edges labelled with the predicate of their contact mode and its continuous value.

Edges and their predicates:
  AtConf(h, q)            region rho_0 (the table) -> gripper h; configuration q (the arm joints)
  AtGrasp(h, o, g)        gripper h -> object o; pose g of the gripper in o's frame
  AtPose(o, p)            the table -> object o resting on it; p its pose in the world
  AtRelativePose(rho, o, p)  region rho -> object o resting on it; p its pose in rho's frame
  Contact(o1, o2)         object o1 -> object o2 (names in sorted order); pose of o2 in o1's frame
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from svip.scene_graph.poses import check_pose

NodeKind = Literal["gripper", "region", "object"]
NODE_KINDS: tuple[str, ...] = ("gripper", "region", "object")

AT_CONF = "AtConf"
AT_GRASP = "AtGrasp"
AT_POSE = "AtPose"
AT_RELATIVE_POSE = "AtRelativePose"
CONTACT = "Contact"

# predicate -> (parent kind, child kind)
EDGE_KINDS: dict[str, tuple[str, str]] = {
    AT_CONF: ("region", "gripper"),
    AT_GRASP: ("gripper", "object"),
    AT_POSE: ("region", "object"),
    AT_RELATIVE_POSE: ("region", "object"),
    CONTACT: ("object", "object"),
}

EdgeKey = tuple[str, str, str]  # (parent, child, predicate)


@dataclass(frozen=True)
class GraphNode:
    """An entity: a gripper (p_H), a region (its frame origin) or an object (p_O)."""

    name: str
    kind: NodeKind
    position: np.ndarray | None = None

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("a graph node needs a name")
        if self.kind not in NODE_KINDS:
            raise ValueError(f"node '{self.name}': unknown kind '{self.kind}' ({NODE_KINDS})")
        if self.position is not None:
            p = np.asarray(self.position, dtype=float).reshape(-1)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise ValueError(f"node '{self.name}': position must be 3 finite numbers")
            object.__setattr__(self, "position", p)


@dataclass(frozen=True)
class Edge:
    """A labelled edge; `pose` (7,) or `configuration` (n,) carries its continuous value."""

    parent: str
    child: str
    predicate: str
    pose: np.ndarray | None = None
    configuration: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.predicate not in EDGE_KINDS:
            raise ValueError(f"unknown edge predicate '{self.predicate}' ({list(EDGE_KINDS)})")
        if self.pose is not None:
            object.__setattr__(self, "pose", check_pose(self.pose, f"{self.label} pose"))
        if self.configuration is not None:
            q = np.asarray(self.configuration, dtype=float).reshape(-1)
            if not np.all(np.isfinite(q)):
                raise ValueError(f"{self.label}: configuration has NaN or inf")
            object.__setattr__(self, "configuration", q)

    @property
    def key(self) -> EdgeKey:
        return (self.parent, self.child, self.predicate)

    @property
    def label(self) -> str:
        return f"{self.predicate}({self.parent}, {self.child})"


@dataclass(frozen=True)
class SceneGraph:
    """Nodes, edges and the time stamp (s) of the observation it was built from."""

    nodes: tuple[GraphNode, ...]
    edges: tuple[Edge, ...]
    stamp: float = 0.0
    _by_name: dict[str, GraphNode] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "nodes", tuple(self.nodes))
        object.__setattr__(self, "edges", tuple(sorted(self.edges, key=lambda e: e.key)))
        by_name: dict[str, GraphNode] = {}
        for node in self.nodes:
            if node.name in by_name:
                raise ValueError(f"scene graph: two nodes named '{node.name}'")
            by_name[node.name] = node
        object.__setattr__(self, "_by_name", by_name)
        seen: set[EdgeKey] = set()
        for edge in self.edges:
            self._check_edge(edge)
            if edge.key in seen:
                raise ValueError(f"scene graph: edge {edge.label} twice")
            seen.add(edge.key)

    def _check_edge(self, edge: Edge) -> None:
        kinds = EDGE_KINDS[edge.predicate]
        for name, kind in zip((edge.parent, edge.child), kinds, strict=True):
            node = self._by_name.get(name)
            if node is None:
                raise ValueError(f"edge {edge.label}: no node named '{name}'")
            if node.kind != kind:
                raise ValueError(f"edge {edge.label}: '{name}' is a {node.kind}, not a {kind}")

    def structure(self) -> frozenset[EdgeKey]:
        """The discrete part, {(parent, child, predicate)}: equal structures = same contact mode."""
        return frozenset(e.key for e in self.edges)

    def same_mode(self, other: SceneGraph) -> bool:
        return self.structure() == other.structure()

    def node(self, name: str) -> GraphNode:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"scene graph has no node '{name}'") from None

    def nodes_of(self, kind: str) -> tuple[GraphNode, ...]:
        return tuple(n for n in self.nodes if n.kind == kind)

    def edges_of(self, predicate: str) -> tuple[Edge, ...]:
        return tuple(e for e in self.edges if e.predicate == predicate)

    def edge(self, parent: str, child: str, predicate: str) -> Edge | None:
        for e in self.edges:
            if e.key == (parent, child, predicate):
                return e
        return None

    def held_by(self, gripper: str) -> str | None:
        """The object a gripper grasps, if any."""
        for e in self.edges_of(AT_GRASP):
            if e.parent == gripper:
                return e.child
        return None

    def describe(self) -> str:
        """One line per edge, e.g. 'AtGrasp(left, socket)'."""
        return "\n".join(e.label for e in self.edges)
