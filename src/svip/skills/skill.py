"""An abstracted bimanual skill: the paper's tuple <G_mid, G_pre, G_eff, pi, phi, xi>."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, replace

from svip.scene_graph.graph import SceneGraph
from svip.scene_graph.sequence import BimanualSegment, Segmentation


@dataclass(frozen=True)
class Skill:
    """A bimanual skill learned from demonstrations.

    g_pre / g_mid / g_eff: the scene graphs before, during and right after the contact-rich part
    (g_eff None when the demonstrations end in contact). policy (pi), generator (phi) and
    validator (xi) name the learned parts (a checkpoint path or a registry key), filled in by
    the training issue.
    """

    name: str
    arms: tuple[str, str]
    objects: tuple[str, ...]
    g_pre: SceneGraph
    g_mid: SceneGraph
    g_eff: SceneGraph | None
    policy: str | None = None
    generator: str | None = None
    validator: str | None = None
    demonstrations: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.name or not self.name[0].isalpha():
            raise ValueError(f"skill name must start with a letter, got {self.name!r}")

    @property
    def ends_in_contact(self) -> bool:
        """The demonstrations end inside the contact-rich part: the effect is DoneBiOp only."""
        return self.g_eff is None

    @classmethod
    def from_segment(cls, segment: BimanualSegment, demo: str = "") -> Skill:
        return cls(
            segment.skill,
            segment.arms,
            segment.objects,
            segment.g_pre,
            segment.g_mid,
            segment.g_eff,
            demonstrations=(demo,) if demo else (),
        )

    def with_learned(
        self, policy: str | None = None, generator: str | None = None, validator: str | None = None
    ) -> Skill:
        return replace(
            self,
            policy=policy or self.policy,
            generator=generator or self.generator,
            validator=validator or self.validator,
        )


def _signature(seg: BimanualSegment) -> tuple:
    eff = seg.g_eff.structure() if seg.g_eff is not None else None
    return (seg.arms, seg.objects, seg.g_pre.structure(), seg.g_mid.structure(), eff)


def collect_skills(segmentations: dict[str, Segmentation]) -> list[Skill]:
    """One Skill per bimanual skill name over many demonstrations (demo name -> segmentation).

    Every demonstration of a skill must give the same arms, objects and G_pre / G_mid / G_eff
    structures; a ValueError names the demonstrations that disagree. The first demonstration (in
    name order) gives the continuous values.
    """
    by_name: dict[str, list[tuple[str, BimanualSegment]]] = defaultdict(list)
    for demo in sorted(segmentations):
        for seg in segmentations[demo].bimanual:
            by_name[seg.skill].append((demo, seg))
    skills = []
    for name, items in by_name.items():
        groups: dict[tuple, list[str]] = defaultdict(list)
        for demo, seg in items:
            groups[_signature(seg)].append(demo)
        if len(groups) > 1:
            detail = "; ".join(f"{len(d)} demos like {d[0]}" for d in groups.values())
            raise ValueError(
                f"skill '{name}': demonstrations disagree on its scene graphs ({detail})"
            )
        demo0, seg0 = items[0]
        skills.append(
            replace(Skill.from_segment(seg0, demo0), demonstrations=tuple(d for d, _ in items))
        )
    return skills
