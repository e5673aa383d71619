"""The observable effect of a learned skill that moves one object from hand to hand (a handoff):
which arms hold it afterwards and which no longer do, as the scene graph's AtGrasp edges show.

A skill with two objects ends at a relative pose of the two (svip.skills.effects.SkillEffect);
a skill with one object has no second frame to express it in, and what it changes is who holds
the object: the handoff's G_pre has AtGrasp(right, cube), its G_eff AtGrasp(left, cube) and no
AtGrasp(right, cube). `svip segment` reads the change off every demonstration's G_pre and
G_eff and writes it into effect.json beside the relative-pose effects (`"kind":
"grasp_change"`); the demonstrations must agree on it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from svip.scene_graph.graph import AT_GRASP, SceneGraph

KIND = "grasp_change"


def unseen_change(present: Iterable, added: Iterable, removed: Iterable, atom) -> str:
    """Why a change of relations is not seen in `present` ("" when it is): an added one
    missing, or a removed one still there; `atom(x)` writes a relation for the message."""
    for x in added:
        if x not in present:
            return f"no {atom(x)}"
    for x in removed:
        if x in present:
            return f"{atom(x)} still there"
    return ""


def holders(graph: SceneGraph, obj: str) -> frozenset[str]:
    """The grippers holding `obj` in a scene graph (its AtGrasp edges)."""
    return frozenset(e.parent for e in graph.edges if e.predicate == AT_GRASP and e.child == obj)


@dataclass(frozen=True)
class GraspChangeSample:
    """One demonstration's view of a one-object skill: who held the object in G_pre and in
    the skill's effect graph."""

    demo: str
    skill: str
    obj: str
    before: frozenset[str]
    after: frozenset[str]


@dataclass(frozen=True)
class GraspChangeEffect:
    """A one-object skill's effect: the arms in `added` hold `obj`, those in `removed` do not.

    Offers the same checks as SkillEffect (`check`, `holds`, `sees`, `objects`) on a
    PlanningScene (one perceived frame, through a fresh scene graph builder) or on the
    monitor's SceneGraph (its AtGrasp edges, with their hysteresis)."""

    skill: str
    obj: str
    added: tuple[str, ...]
    removed: tuple[str, ...] = ()
    demonstrations: int = 0

    def __post_init__(self) -> None:
        if not self.skill or not self.skill[0].isalpha():
            raise ValueError(f"effect: skill name must start with a letter, got {self.skill!r}")
        if not self.obj:
            raise ValueError(f"effect '{self.skill}': names no object")
        object.__setattr__(self, "added", tuple(sorted(map(str, self.added))))
        object.__setattr__(self, "removed", tuple(sorted(map(str, self.removed))))
        if not self.added and not self.removed:
            raise ValueError(f"effect '{self.skill}': no grasp changes; nothing to observe")
        if set(self.added) & set(self.removed):
            raise ValueError(f"effect '{self.skill}': an arm both takes and lets go of {self.obj}")

    @property
    def objects(self) -> tuple[str, ...]:
        return (self.obj,)

    def check(self, scene: Any, held: Any = None) -> tuple[bool, str]:
        """Whether the grasp change is seen, and why not (`held`, the held account's poses,
        says nothing of who holds: the grasps are read from the scene)."""
        from svip.planning.scene import PlanningScene

        if isinstance(scene, PlanningScene):
            if self.obj not in scene.objects:
                return False, f"{self.obj} not seen"
            graph = scene.scene_graph()
        elif isinstance(scene, SceneGraph):
            graph = scene
        else:
            raise TypeError(f"effect: expected a PlanningScene or a SceneGraph, got {type(scene)}")
        held_by = holders(graph, self.obj)
        why = unseen_change(
            held_by, self.added, self.removed, lambda a: f"AtGrasp({a}, {self.obj})"
        )
        if why:
            return False, why
        return True, f"{self.obj} held by {', '.join(sorted(held_by)) or 'no arm'}"

    def holds(self, scene: Any, held: Any = None) -> bool:
        return self.check(scene)[0]

    def sees(self, scene: Any, held: Any = None) -> bool:
        """The object is perceived (a graph keeps every object once seen)."""
        if isinstance(scene, SceneGraph):
            return any(n.name == self.obj for n in scene.nodes)
        return self.obj in scene.objects

    def describe(self) -> str:
        """One line, as `svip segment` prints it."""
        change = [f"+AtGrasp({a}, {self.obj})" for a in self.added]
        change += [f"-AtGrasp({a}, {self.obj})" for a in self.removed]
        return f"effect of {self.skill}: {' '.join(change)} ({self.demonstrations} demonstrations)"

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": KIND,
            "skill": self.skill,
            "object": self.obj,
            "grasp": {"added": list(self.added), "removed": list(self.removed)},
            "demonstrations": self.demonstrations,
        }

    @classmethod
    def from_dict(cls, raw: Any, where: str) -> GraspChangeEffect:
        if not isinstance(raw, dict):
            raise ValueError(f"{where}: an effect must be a mapping, got {type(raw).__name__}")
        try:
            grasp = raw["grasp"]
            if not isinstance(grasp, dict):
                raise TypeError("'grasp' must be a mapping with 'added' and 'removed'")
            return cls(
                skill=str(raw["skill"]),
                obj=str(raw["object"]),
                added=tuple(grasp["added"]),
                removed=tuple(grasp.get("removed", ())),
                demonstrations=int(raw.get("demonstrations", 0)),
            )
        except KeyError as exc:
            raise ValueError(f"{where}: missing key {exc}") from exc
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: bad grasp-change effect: {exc}") from exc


def grasp_change_from_samples(samples: Iterable[GraspChangeSample]) -> GraspChangeEffect:
    """One skill's grasp change over its demonstrations, which must agree on it."""
    samples = list(samples)
    if not samples:
        raise ValueError("effect: no demonstrations")
    first = samples[0]
    changes = {(s.obj, s.after - s.before, s.before - s.after) for s in samples}
    if len(changes) > 1:
        raise ValueError(
            f"skill '{first.skill}': demonstrations disagree on the grasp change: "
            + "; ".join(f"{o}: +{sorted(a)} -{sorted(r)}" for o, a, r in sorted(changes, key=str))
        )
    obj, added, removed = changes.pop()
    return GraspChangeEffect(first.skill, obj, tuple(added), tuple(removed), len(samples))
