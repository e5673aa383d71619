"""Observable effects of learned bimanual skills: what the robot sees when a skill is done.

A learned skill (a BiOperation) ends when its effect is observed, not when a simulator says so.
The effect is read from the demonstrations' perception, as they show it at the skill's end: the
change of contact mode from G_pre (for the insertion: Contact(peg, socket) added) and the
relative pose of the skill's objects: the smaller object's perceived frame (the peg's centre and
principal-axis yaw) in the larger one's (the socket's), with a tolerance per component of a few
standard deviations of the demonstrations plus a floor for perception error, and on the deep
side of `along` a slack for a peg pushed further in than the demonstrations ended (config
effects.yaml). `svip segment` writes it as effect.json beside the skill's domain.

The relative pose is expressed so that the perceived boxes' symmetry cannot flip the verdict: a
box's principal axis has no direction (its yaw is known modulo a half turn), so the components
are the child's distance along the frame object's axis taken positive (`along`), its offset
across that axis with the sign that direction gives (`across`), its height difference (`up`),
and the angle between the two axes modulo a half turn, in (-90, 90] degrees (`yaw`). Turning
either box by a half turn changes none of them. A peg touching the socket from outside (beside
it, or its tip on a wall) differs from an inserted one by centimetres in `along` or `across`,
or by the axes' angle, far beyond the tolerances.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from svip.config import ConfigError, config_loader, load_yaml
from svip.files import FileError, read_json, reraised_naming, write_json_atomic
from svip.planning.scene import PlanningScene
from svip.scene_graph.builder import cloud_gap
from svip.scene_graph.graph import CONTACT, SceneGraph
from svip.scene_graph.held_account import HeldAccount, HeldAccountSettings
from svip.scene_graph.observation import Observation
from svip.scene_graph.poses import invert, yaw_of
from svip.scene_graph.sequence import BimanualSegment, GraphSequence
from svip.skills.grasp_effect import KIND as GRASP_CHANGE
from svip.skills.grasp_effect import (
    GraspChangeEffect,
    GraspChangeSample,
    grasp_change_from_samples,
    unseen_change,
)
from svip.skills.grasp_effect import holders as grasp_holders

FORMAT = "svip-skill-effect/1"
EFFECT_NAME = "effect.json"
COMPONENTS = ("along_m", "across_m", "up_m", "yaw_rad")
# Where an effect's relative pose is read: the objects' poses by the robot's held account
# (svip.scene_graph.held_account: both objects held, the grasps fixed at the picks, forward
# kinematics) or as perceived in the frame (a skill that ends with an object let go).
HELD, PERCEIVED = "held", "perceived"
Poses = Mapping[str, np.ndarray]  # object -> world pose (7,) by the held account


# -- settings -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ArrestSettings:
    """effects.yaml `arrest`: where a held child coming in was stopped decides what its later
    readings mean (EffectWatch). stop_m: it moved less than this along the frame object's axis
    between two frames: it stopped (the arrest); jam_m .. window_m: an arrest this much
    shallower than the demonstrations ended is a jam (beyond window_m it is a pause in the
    approach, not at the frame object); release_m: a jammed child read this far back out of the
    jam moves with the fingers again."""

    stop_m: float
    jam_m: float
    window_m: float
    release_m: float

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], where: str = "effects.yaml") -> ArrestSettings:
        names = ("stop_m", "jam_m", "window_m", "release_m")
        try:
            settings = cls(*(float(raw[name]) for name in names))
        except KeyError as exc:
            raise ValueError(f"{where}: missing key arrest.{exc.args[0]}") from exc
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: arrest: {exc}") from exc
        if not (settings.stop_m > 0 and 0 < settings.jam_m < settings.window_m):
            raise ValueError(f"{where}: arrest needs 0 < stop_m and 0 < jam_m < window_m")
        if settings.release_m <= 0:
            raise ValueError(f"{where}: arrest.release_m must be > 0")
        return settings


@dataclass(frozen=True)
class EffectSettings:
    """config/effects.yaml: how effects are read from demonstrations and watched."""

    frames_per_demo: int
    std_multiple: float
    floor: tuple[float, float, float, float]  # along, across, up (m), yaw (rad)
    deeper_m: float  # extra tolerance below the expected `along`
    watch_frames: int
    held_account: HeldAccountSettings = field(default_factory=HeldAccountSettings)
    still_m: float = 0.008  # a held effect counts while its relative pose moves less per frame
    # a held effect counts while its child reads no more than this shallower than the
    # demonstrations ended (`along` above the expected; 0 leaves it to the effect's tolerance)
    shallower_m: float = 0.0
    arrest: ArrestSettings | None = None  # None: a held effect's arrest is not asked for

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], where: str = "effects.yaml") -> EffectSettings:
        try:
            floor = raw["floor"]
            settings = cls(
                int(raw["frames_per_demo"]),
                float(raw["std_multiple"]),
                (
                    float(floor["along_m"]),
                    float(floor["across_m"]),
                    float(floor["up_m"]),
                    math.radians(float(floor["yaw_deg"])),
                ),
                float(raw["deeper_m"]),
                int(raw["watch_frames"]),
                HeldAccountSettings.from_dict(raw["held_account"], where),
                float(raw["still_m"]),
                float(raw["shallower_m"]),
                None if raw["arrest"] is None else ArrestSettings.from_dict(raw["arrest"], where),
            )
        except ConfigError:
            raise
        except KeyError as exc:
            raise ValueError(f"{where}: missing key {exc}") from exc
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: {exc}") from exc
        if settings.frames_per_demo < 1 or settings.watch_frames < 1:
            raise ValueError(f"{where}: frames_per_demo and watch_frames must be >= 1")
        if settings.still_m <= 0:
            raise ValueError(f"{where}: still_m must be > 0")
        if settings.shallower_m < 0:
            raise ValueError(f"{where}: shallower_m must be >= 0")
        if settings.std_multiple < 0 or min(settings.floor) <= 0 or settings.deeper_m < 0:
            raise ValueError(f"{where}: std_multiple and deeper_m must be >= 0 and every floor > 0")
        return settings


@config_loader
def load_effect_settings(name: str = "effects.yaml") -> EffectSettings:
    return EffectSettings.from_dict(load_yaml(name), name)


# -- the relative pose ----------------------------------------------------------------------------
def wrap_half_turn(angle: float) -> float:
    """An angle between two undirected axes, in (-pi/2, pi/2]."""
    return float(math.pi / 2 - (math.pi / 2 - angle) % math.pi)


def relative_frame(
    child_centre: np.ndarray, child_yaw: float, frame_centre: np.ndarray, frame_yaw: float
) -> np.ndarray:
    """(along, across, up, yaw) of the child's perceived frame in the frame object's, blind to
    either box's half-turn ambiguity (see the module docstring)."""
    d = np.asarray(child_centre, dtype=float) - np.asarray(frame_centre, dtype=float)
    c, s = math.cos(frame_yaw), math.sin(frame_yaw)
    x, y = c * d[0] + s * d[1], -s * d[0] + c * d[1]
    sign = 1.0 if x >= 0 else -1.0
    return np.array([abs(x), sign * y, float(d[2]), wrap_half_turn(child_yaw - frame_yaw)])


def _from_pose7(child_in_frame: np.ndarray) -> np.ndarray:
    """relative_frame of a child pose (7,) given in the frame object's frame."""
    return relative_frame(child_in_frame[:3], yaw_of(child_in_frame[3:]), np.zeros(3), 0.0)


def _pair(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


# -- the effect -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class SkillEffect:
    """A skill's observable effect.

    skill: its name in PDDL (`insert`); child / frame: the object whose pose is checked and the
    object whose frame it is expressed in; expected / below / above: (along m, across m, up m,
    yaw rad), the effect holds where every component lies in [expected - below, expected +
    above]; spread: the demonstrations' standard deviation of each (for the record); contact_added /
    contact_removed: object pairs (sorted) whose Contact the skill makes or breaks;
    contact_distance_m: two perceived clouds this close touch (the scene graph's Contact, off
    threshold: once on, it holds until beyond it); demonstrations / frames: how many went in;
    poses: where the relative pose is read (HELD: the robot's held account of both objects,
    PERCEIVED: the perceived frame).
    """

    skill: str
    child: str
    frame: str
    expected: tuple[float, float, float, float]
    below: tuple[float, float, float, float]
    above: tuple[float, float, float, float]
    contact_added: tuple[tuple[str, str], ...] = ()
    contact_removed: tuple[tuple[str, str], ...] = ()
    contact_distance_m: float = 0.03
    spread: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    demonstrations: int = 0
    frames: int = 0
    poses: str = PERCEIVED

    def __post_init__(self) -> None:
        if self.poses not in (HELD, PERCEIVED):
            raise ValueError(
                f"effect '{self.skill}': poses must be '{HELD}' or '{PERCEIVED}', "
                f"got {self.poses!r}"
            )
        if not self.skill or not self.skill[0].isalpha():
            raise ValueError(f"effect: skill name must start with a letter, got {self.skill!r}")
        if not self.child or not self.frame or self.child == self.frame:
            raise ValueError(f"effect '{self.skill}': needs two different objects")
        for name in ("expected", "below", "above", "spread"):
            values = tuple(float(v) for v in getattr(self, name))
            if len(values) != 4 or not all(math.isfinite(v) for v in values):
                raise ValueError(f"effect '{self.skill}': {name} must be 4 finite numbers")
            object.__setattr__(self, name, values)
        if min(self.below + self.above) <= 0:
            raise ValueError(f"effect '{self.skill}': every tolerance must be > 0")
        for name in ("contact_added", "contact_removed"):
            pairs = tuple(_pair(*map(str, p)) for p in getattr(self, name))
            object.__setattr__(self, name, pairs)

    @property
    def objects(self) -> tuple[str, str]:
        return (self.child, self.frame)

    # -- checks -------------------------------------------------------------------------------
    def check(
        self, scene: PlanningScene | SceneGraph, held: Poses | None = None
    ) -> tuple[bool, str]:
        """Whether the effect holds in what the robot perceives and knows, and why not.

        Contacts: a PlanningScene's (one perceived frame) from its objects' clouds, a
        SceneGraph's (the monitor's Gr(s), with hysteresis) from its Contact edges. The
        relative pose, for a HELD effect: from `held`, the robot's held account of both objects
        (object -> world pose); an object it does not hold fails the check. For a PERCEIVED
        one: the scene's centres and yaws, or the graph's Contact edge of the two objects (the
        builder's belief of both frames; without that edge the pose is unknown).
        """
        if isinstance(scene, SceneGraph):
            return self._check_graph(scene, held or {})
        if isinstance(scene, PlanningScene):
            return self._check_scene(scene, held or {})
        raise TypeError(f"effect: expected a PlanningScene or a SceneGraph, got {type(scene)}")

    def holds(self, scene: PlanningScene | SceneGraph, held: Poses | None = None) -> bool:
        return self.check(scene, held)[0]

    def sees(self, scene: PlanningScene | SceneGraph, held: Poses | None = None) -> bool:
        """Both objects are perceived (a graph keeps every object once seen) or, for a HELD
        effect, held by the account."""
        if isinstance(scene, SceneGraph):
            names = {n.name for n in scene.nodes}
        else:
            names = set(scene.objects)
        if self.poses == HELD:
            names |= set(held or {})
        return all(n in names for n in self.objects)

    def held_relative(self, held: Poses) -> np.ndarray | None:
        """(along, across, up, yaw) of the child in the frame object's frame by the held
        account, or None when it lacks either."""
        if any(n not in held for n in self.objects):
            return None
        child, frame = (np.asarray(held[n], dtype=float) for n in self.objects)
        return relative_frame(child[:3], yaw_of(child[3:]), frame[:3], yaw_of(frame[3:]))

    def _check_held(self, held: Poses) -> tuple[bool, str]:
        relative = self.held_relative(held)
        if relative is None:
            missing = [n for n in self.objects if n not in held]
            return False, f"{', '.join(missing)} not held by the robot's account"
        return self.check_relative(relative)

    def check_relative(self, relative: np.ndarray) -> tuple[bool, str]:
        """The relative-pose part alone, on (along, across, up, yaw)."""
        for name, have, want, below, above in zip(
            COMPONENTS, relative, self.expected, self.below, self.above, strict=True
        ):
            if not want - below <= have <= want + above:
                unit = "deg" if name == "yaw_rad" else "m"
                k = math.degrees(1.0) if name == "yaw_rad" else 1.0
                return False, (
                    f"{self.child} in {self.frame}'s frame: {name.rsplit('_', 1)[0]} "
                    f"{have * k:.4f} {unit}, expected {(want - below) * k:.4f} .. "
                    f"{(want + above) * k:.4f}"
                )
        return True, f"{self.child} in {self.frame}'s frame within tolerance"

    def _check_contacts(self, touching: set[tuple[str, str]]) -> tuple[bool, str]:
        contact = lambda pair: f"Contact({', '.join(pair)})"  # noqa: E731
        why = unseen_change(touching, self.contact_added, self.contact_removed, contact)
        return not why, why

    def _check_scene(self, scene: PlanningScene, held: Poses) -> tuple[bool, str]:
        missing = [n for n in self.objects if n not in scene.objects and n not in held]
        if missing:
            return False, f"{', '.join(missing)} not seen"
        touching = set()
        for a, b in {*self.contact_added, *self.contact_removed}:
            if a in scene.objects and b in scene.objects:
                gap = cloud_gap(
                    scene.objects[a].cloud, scene.objects[b].cloud, self.contact_distance_m
                )
                if gap <= self.contact_distance_m:
                    touching.add((a, b))
        ok, why = self._check_contacts(touching)
        if not ok:
            return ok, why
        if self.poses == HELD:
            return self._check_held(held)
        child, frame = scene.objects[self.child], scene.objects[self.frame]
        return self.check_relative(relative_frame(child.centre, child.yaw, frame.centre, frame.yaw))

    def _check_graph(self, graph: SceneGraph, held: Poses) -> tuple[bool, str]:
        touching = {_pair(e.parent, e.child) for e in graph.edges if e.predicate == CONTACT}
        ok, why = self._check_contacts(touching)
        if not ok:
            return ok, why
        if self.poses == HELD:
            return self._check_held(held)
        a, b = _pair(self.child, self.frame)
        edge = graph.edge(a, b, CONTACT)
        if edge is None or edge.pose is None:
            return False, f"no relative pose of {self.child} and {self.frame} (not in contact)"
        child_in_frame = edge.pose if edge.parent == self.frame else invert(edge.pose)
        return self.check_relative(_from_pose7(child_in_frame))

    # -- files --------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        def named(values: tuple[float, ...]) -> dict[str, float]:
            return {k: round(float(v), 6) for k, v in zip(COMPONENTS, values, strict=True)}

        return {
            "skill": self.skill,
            "object": self.child,
            "frame": self.frame,
            "relative_pose": {
                "expected": named(self.expected),
                "below": named(self.below),
                "above": named(self.above),
                "spread": named(self.spread),
            },
            "contact": {
                "added": [list(p) for p in self.contact_added],
                "removed": [list(p) for p in self.contact_removed],
                "distance_m": self.contact_distance_m,
            },
            "poses": self.poses,
            "demonstrations": self.demonstrations,
            "frames": self.frames,
        }

    @classmethod
    def from_dict(cls, raw: Any, where: str) -> SkillEffect:
        if not isinstance(raw, dict):
            raise ValueError(f"{where}: an effect must be a mapping, got {type(raw).__name__}")
        key = "skill"
        try:
            pose, contact = raw["relative_pose"], raw["contact"]
            values = {}
            for part in ("expected", "below", "above", "spread"):
                key = f"relative_pose.{part}"
                values[part] = tuple(float(pose[part][c]) for c in COMPONENTS)
            key = "contact"
            return cls(
                skill=str(raw["skill"]),
                child=str(raw["object"]),
                frame=str(raw["frame"]),
                expected=values["expected"],
                below=values["below"],
                above=values["above"],
                spread=values["spread"],
                contact_added=tuple(tuple(p) for p in contact["added"]),
                contact_removed=tuple(tuple(p) for p in contact["removed"]),
                contact_distance_m=float(contact["distance_m"]),
                demonstrations=int(raw.get("demonstrations", 0)),
                frames=int(raw.get("frames", 0)),
                poses=str(raw.get("poses", PERCEIVED)),
            )
        except KeyError as exc:
            raise ValueError(f"{where}: missing key {exc} (in {key})") from exc
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: bad {key}: {exc}") from exc

    def save(self, path: str | Path) -> Path:
        """This effect alone as an effect file (atomic)."""
        return save_effects(path, [self])

    @classmethod
    def load(cls, path: str | Path, skill: str | None = None) -> SkillEffect:
        """The effect of `skill` (or the only one) in an effect file."""
        effects = read_effects(path)
        if skill is None:
            if len(effects) != 1:
                raise ValueError(f"{path}: {len(effects)} effects; name the skill")
            return next(iter(effects.values()))
        if skill not in effects:
            raise ValueError(f"{path}: no effect of skill '{skill}' (has {', '.join(effects)})")
        return effects[skill]


def save_effects(path: str | Path, effects: Iterable[SkillEffect | GraspChangeEffect]) -> Path:
    document = {"format": FORMAT, "effects": [e.to_dict() for e in effects]}
    return write_json_atomic(Path(path), document)


def read_effects(path: str | Path) -> dict[str, SkillEffect | GraspChangeEffect]:
    """Skill name -> effect, from one effect file; a ValueError names the file and the key."""
    path = Path(path)
    hint = "run `svip segment DEMOS --out DIR` and copy the skill's effect.json"
    document = read_json(path, "a skill effect file", hint)
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        got = document.get("format") if isinstance(document, dict) else type(document).__name__
        raise FileError(f"{path}: format {got!r}, expected {FORMAT!r}", hint)
    raw = document.get("effects")
    if not isinstance(raw, list):
        raise FileError(f"{path}: missing key 'effects' (a list)", hint)
    effects: dict[str, SkillEffect | GraspChangeEffect] = {}
    for i, item in enumerate(raw):
        where = f"{path}: effects[{i}]"
        try:
            if isinstance(item, dict) and item.get("kind") == GRASP_CHANGE:
                effect = GraspChangeEffect.from_dict(item, where)
            else:
                effect = SkillEffect.from_dict(item, where)
        except (KeyError, TypeError, ValueError) as exc:
            raise reraised_naming(where, exc, hint) from exc
        if effect.skill in effects:
            raise FileError(f"{path}: effects[{i}]: skill '{effect.skill}' given twice", hint)
        effects[effect.skill] = effect
    return effects


def load_effects(skill_dirs: Iterable[str | Path]) -> dict[str, SkillEffect | GraspChangeEffect]:
    """Skill name -> effect over the skill folders (each with its effect.json)."""
    out: dict[str, SkillEffect | GraspChangeEffect] = {}
    for folder in skill_dirs:
        for name, effect in read_effects(Path(folder) / EFFECT_NAME).items():
            if name in out:
                raise ValueError(f"{folder}: skill '{name}' has an effect in two skill folders")
            out[name] = effect
    return out


# -- watching -------------------------------------------------------------------------------------
@dataclass
class EffectWatch:
    """Debounce: the effect counts as observed while it held in the last `frames` consecutive
    observations (give it one per perceived frame; one lucky noisy frame does not end a
    skill). An observation that misses one of the objects neither counts nor resets (as the
    scene graph's dwell: a segmenter dropping the peg for a frame says nothing of where it is).
    A HELD effect counts only while its relative pose moved less than `still_m` since the last
    observation (the demonstrations end still, the peg against the pin: a peg passing through
    the tolerance on its way in is not done yet; 0 leaves that out), and only while the child
    reads no more than `shallower_m` shallower than the demonstrations ended (`along` above the
    expected; 0 leaves that to the effect's tolerance). Why: the account reads a peg that did
    not slide in the fingers within a few millimetres of the truth (against the pin +-4.7 mm
    over 8 scripted insertions), while the effect's shallow-side tolerance (3 standard deviations
    of the demonstrations plus a floor) admits a peg stopped 5-10 mm short of the pin, where a
    learned insertion that jams in the tube creeps to a stop (see docs/decisions.md, "A peg
    stopped short of the pin"); a slide only makes it read deeper, never shallower. `update`
    returns whether it is observed now; `why` says what failed last.

    With `arrest` (effects.yaml), a HELD effect counts only once the child, coming in, has been
    seen to stop: moved less than `arrest.stop_m` along the frame object's axis between two
    observations. Where it stopped decides. Stopped more than `arrest.jam_m` (and no more than
    `arrest.window_m`) shallower than the demonstrations ended, it is jammed: the account is
    right up to the stop (the fingers have not slid yet), so every later reading deeper than
    the stop is the fingers sliding along a child that stays, and is taken back to the stop
    (`slid_m` adds up how far); it is not done until read `arrest.release_m` back out of the
    jam (pulled out: it moves with the fingers again, the slide kept), and its next stop
    decides again. Why: the held account reads a jammed peg right up to where it stops; as the
    policy pushes on, the fingers slide along it and the account reads it ever deeper, past the
    pin, standing still at the end, which the stillness rule alone takes for done. And a peg
    read too deep while still coming in may pass the effect's tolerance before it reaches the
    pin: a stop is asked for first. The traces behind the numbers are in docs/decisions.md,
    "A jammed peg is read where it stopped"."""

    effect: SkillEffect | GraspChangeEffect
    frames: int
    still_m: float = 0.0
    shallower_m: float = 0.0
    arrest: ArrestSettings | None = None
    streak: int = 0
    why: str = "not observed yet"
    observations: int = field(default=0)
    last_relative: np.ndarray | None = None
    # the arrest (a HELD effect with `arrest`): the child's `along` where it stopped (None: not
    # stopped since it came in), where it jammed (None: not jammed), and how far the fingers
    # have slid along it since it jammed (added to every later reading of the account)
    arrested: float | None = None
    jam: float | None = None
    slid_m: float = 0.0

    @classmethod
    def from_settings(
        cls,
        effect: SkillEffect | GraspChangeEffect,
        settings: EffectSettings,
        frames: int | None = None,
    ) -> EffectWatch:
        """The watch effects.yaml describes (its frames unless `frames`, stillness, shallow
        limit and arrest): the one way the executive's cell and the monitor make theirs, so
        they agree."""
        frames = settings.watch_frames if frames is None else frames
        return cls(effect, frames, settings.still_m, settings.shallower_m, settings.arrest)

    def __post_init__(self) -> None:
        if self.frames < 1:
            raise ValueError(f"EffectWatch: frames must be >= 1, got {self.frames}")
        if self.still_m < 0:
            raise ValueError(f"EffectWatch: still_m must be >= 0, got {self.still_m}")
        if self.shallower_m < 0:
            raise ValueError(f"EffectWatch: shallower_m must be >= 0, got {self.shallower_m}")

    @property
    def jammed(self) -> bool:
        """The child stopped short of where the demonstrations ended and was not pulled out."""
        return self.jam is not None

    def update(
        self, scene: PlanningScene | SceneGraph, held: Poses | None = None, frames: float = 1.0
    ) -> bool:
        """One observation, with the held account's poses (object -> world pose) for an
        effect read from them. `frames`: the cell's time since the last observation, in camera
        frames (1: the next frame); the lengths per frame (`still_m`, `arrest.stop_m`) are of
        one, and are taken times it, so that what they ask is a speed. Why: the monitor gets
        fresh perception at irregular times of the cell's clock when perception falls behind
        (each frame lands on the first joint state at or after its stamp): through the graph
        two observations 0.02 s apart read a peg coming in at 70 mm/s as moved 1.4 mm, a
        stop, and a jam 20 mm short of the pin (docs/decisions.md, "The graph's insertion,
        stepped and watched as in process")."""
        self.observations += 1
        if not self.effect.sees(scene, held):
            self.why = f"{' or '.join(self.effect.objects)} not seen"
            return self.observed
        ok, self.why = self.effect.check(scene, held)
        is_held = getattr(self.effect, "poses", None) == HELD
        relative = self.effect.held_relative(held or {}) if is_held else None
        last = self.last_relative
        if is_held and (self.still_m > 0 or self.arrest is not None):
            self.last_relative = relative
        if self.still_m > 0 and is_held:
            if ok and relative is not None and last is not None:
                moved = float(np.max(np.abs(relative[:3] - last[:3])))
                if moved >= self.still_m * frames:
                    ok = False
                    self.why = (
                        f"{self.effect.child} still moving in {self.effect.frame}'s frame "
                        f"({moved * 1000:.1f} mm since the last frame)"
                    )
            elif ok and last is None:
                ok = False  # stillness needs a frame before
                self.why = f"{self.effect.child} in {self.effect.frame}'s frame: first frame"
        if relative is not None and self.arrest is not None:
            relative = self._arrested(relative, last, frames)
            if ok and self.arrested is None:
                ok = False
                self.why = f"{self.effect.child} not seen to stop since it came in"
            elif ok and self.jam is not None:
                ok = False
                self.why = (
                    f"{self.effect.child} jammed: it stopped "
                    f"{(self.jam - self.effect.expected[0]) * 1000:.1f} mm shallower than the "
                    f"demonstrations ended and the fingers slid {self.slid_m * 1000:.1f} mm "
                    "along it since"
                )
            elif ok and self.slid_m > 0:  # read past an earlier jam's slide
                ok, self.why = self.effect.check_relative(relative)
        if ok and self.shallower_m > 0 and is_held and relative is not None:
            short = float(relative[0]) - self.effect.expected[0]
            if short > self.shallower_m:
                ok = False
                self.why = (
                    f"{self.effect.child} in {self.effect.frame}'s frame: {short * 1000:.1f} mm "
                    f"shallower than the demonstrations ended (at most "
                    f"{self.shallower_m * 1000:.1f})"
                )
        self.streak = self.streak + 1 if ok else 0
        return self.observed

    def _arrested(
        self, relative: np.ndarray, last: np.ndarray | None, frames: float = 1.0
    ) -> np.ndarray:
        """The account's reading taken past any slide since a jam, with the arrest and the jam
        brought up to date (the class docstring)."""
        arrest, expected = self.arrest, self.effect.expected[0]
        assert arrest is not None
        along = float(relative[0]) + self.slid_m
        if self.jam is not None and along < self.jam:  # the fingers slid along it
            self.slid_m += self.jam - along
            along = self.jam
        if self.arrested is not None and along > self.arrested + arrest.release_m:
            self.arrested = self.jam = None  # pulled back out: its next stop decides
        if (
            self.arrested is None
            and last is not None
            and abs(float(relative[0] - last[0])) < arrest.stop_m * frames
            and along - expected <= arrest.window_m
        ):
            self.arrested = along
            if along - expected > arrest.jam_m:
                self.jam = along
        out = np.array(relative, dtype=float)
        out[0] = along
        return out

    @property
    def observed(self) -> bool:
        return self.streak >= self.frames

    def reset(self) -> None:
        self.streak, self.observations, self.why = 0, 0, "not observed yet"
        self.last_relative = None
        self.arrested = self.jam = None
        self.slid_m = 0.0


class GraspWatchReset:
    """Starts a watch afresh when its child is taken at a new grasp (`update(watches,
    grasps)`, the held account's grasps: object -> (arm, grasp pose)). Why: what a watch learnt
    of an attempt (where the child stopped, how far the fingers slid along it since) is of that
    grasp; after a re-pick it would read the new attempt against the old one. The executive's
    watch starts afresh with each run of the skill; the monitor's lives for the episode and is
    reset so, and the two then read a new attempt alike."""

    def __init__(self) -> None:
        self._grasps: dict[str, tuple[str, np.ndarray]] = {}  # watch -> its child's last grasp

    def update(
        self, watches: Mapping[str, EffectWatch], grasps: Mapping[str, tuple[str, np.ndarray]]
    ) -> list[str]:
        """Reset the watches whose child is held at a grasp other than the last one seen
        (the first one included); the names of those reset."""
        reset = []
        for name, watch in watches.items():
            child = getattr(watch.effect, "child", None)
            grasp = grasps.get(child) if child is not None else None
            if grasp is None:
                continue  # released or not taken: the watch keeps what it saw
            last = self._grasps.get(name)
            if last is None or last[0] != grasp[0] or not np.array_equal(last[1], grasp[1]):
                watch.reset()
                reset.append(name)
                self._grasps[name] = (grasp[0], np.array(grasp[1], dtype=float))
        return reset


# -- from demonstrations --------------------------------------------------------------------------
@dataclass(frozen=True)
class EffectSample:
    """One demonstration's view of a skill's effect: the objects, the relative poses of its
    effect frames, and the contact pairs of G_pre and of the effect's graph."""

    demo: str
    skill: str
    child: str
    frame: str
    relative: np.ndarray  # (F, 4)
    contacts_before: frozenset[tuple[str, str]]
    contacts_after: frozenset[tuple[str, str]]
    poses: str = PERCEIVED  # where `relative` was read (HELD: the held account)


def _contacts(graph: SceneGraph, objects: Iterable[str]) -> frozenset[tuple[str, str]]:
    names = set(objects)
    return frozenset(
        _pair(e.parent, e.child)
        for e in graph.edges
        if e.predicate == CONTACT and e.parent in names and e.child in names
    )


def _seen(obs: Observation, name: str) -> bool:
    return obs.object_centres.get(name) is not None and obs.object_yaw.get(name) is not None


def _footprint(observations: list[Observation], name: str) -> float:
    areas = [
        float(h[0] * h[1])
        for o in observations
        if (h := o.object_half_extents.get(name)) is not None
    ]
    return float(np.median(areas)) if areas else 0.0


def effect_sample(
    demo: str,
    seg: BimanualSegment,
    sequence: GraphSequence,
    observations: list[Observation],
    settings: EffectSettings,
    release_opening: float = 0.93,
) -> EffectSample | GraspChangeSample:
    """The effect of one bimanual segment as this demonstration shows it (one object: who
    holds it before and after, svip.skills.grasp_effect); two: its last frames when the
    contact-rich part runs to the end, else its first frames of T_eff. The frame object is
    the one with the larger perceived footprint during G_pre (the socket). Two objects both
    held in G_pre (the insertion) have their relative pose read from the held account
    (svip.scene_graph.held_account, replayed over the demonstration as the scene graph
    monitor runs it; `release_opening`: the scene graph's AtGrasp off threshold), else from the
    perceived frames."""
    if len(seg.objects) == 1:  # a handoff: who holds the object changes (grasp_effect)
        (obj,) = seg.objects
        after = sequence.frames[seg.t_mid[1] - 1] if seg.ends_in_contact else seg.g_eff
        return GraspChangeSample(
            demo, seg.skill, obj, grasp_holders(seg.g_pre, obj), grasp_holders(after, obj)
        )
    if len(seg.objects) != 2:
        raise ValueError(
            f"{demo}: skill '{seg.skill}' holds {seg.objects}; an effect needs one object "
            "(a grasp change) or two (their relative pose)"
        )
    pre = observations[seg.t_pre[0] : seg.t_pre[1]] or observations[: seg.t_mid[0] + 1]
    a, b = seg.objects
    frame, child = (a, b) if _footprint(pre, a) >= _footprint(pre, b) else (b, a)
    if seg.ends_in_contact:
        window = range(seg.t_mid[1] - 1, seg.t_mid[0] - 1, -1)
        after = sequence.frames[seg.t_mid[1] - 1]
    else:
        window = range(*seg.t_eff)
        after = seg.g_eff
    held_at_start = bool(grasp_holders(seg.g_pre, a)) and bool(grasp_holders(seg.g_pre, b))
    poses = HELD if held_at_start else PERCEIVED
    accounts = (
        _held_poses(sequence, observations, settings, release_opening, max(window) + 1)
        if held_at_start
        else {}
    )
    relative_at: dict[int, np.ndarray] = {}
    for k in window:
        if poses == HELD:
            held = accounts.get(k, {})
            if child not in held or frame not in held or not _seen(observations[k], child):
                continue  # camera frames only: between them the joints repeat the last frame
            c, f = held[child], held[frame]
            relative_at[k] = relative_frame(c[:3], yaw_of(c[3:]), f[:3], yaw_of(f[3:]))
        elif _seen(observations[k], child) and _seen(observations[k], frame):
            o = observations[k]
            relative_at[k] = relative_frame(
                o.object_centres[child], o.object_yaw[child],
                o.object_centres[frame], o.object_yaw[frame],
            )  # fmt: skip
        if len(relative_at) == settings.frames_per_demo:
            break
    if not relative_at:
        where = "holds both objects" if poses == HELD else "sees both objects"
        raise ValueError(f"{demo}: skill '{seg.skill}': no frame at its end {where}")
    relative = np.array([relative_at[k] for k in sorted(relative_at)])
    return EffectSample(
        demo,
        seg.skill,
        child,
        frame,
        relative,
        _contacts(seg.g_pre, seg.objects),
        _contacts(after, seg.objects),
        poses,
    )


def _held_poses(
    sequence: GraphSequence,
    observations: list[Observation],
    settings: EffectSettings,
    release_opening: float,
    end: int,
) -> dict[int, dict[str, np.ndarray]]:
    """Frame index -> the held account's poses, over the first `end` frames."""
    account = HeldAccount(settings.held_account, release_opening)
    return {k: account.update(observations[k], sequence.frames[k]) for k in range(end)}


def effect_from_samples(
    samples: list[EffectSample], settings: EffectSettings, contact_distance_m: float
) -> SkillEffect:
    """One skill's effect over its demonstrations: the pooled frames' mean (the yaw as a
    circular mean modulo a half turn) and std; tolerance = std_multiple * std + floor on either
    side, and deeper_m more below `along`. The demonstrations must agree on the objects and the
    contact change."""
    if not samples:
        raise ValueError("effect: no demonstrations")
    skill = samples[0].skill
    first = samples[0]
    for s in samples[1:]:
        if (s.child, s.frame) != (first.child, first.frame):
            raise ValueError(
                f"skill '{skill}': {s.demo} has {s.child} in {s.frame}, {first.demo} has "
                f"{first.child} in {first.frame}"
            )
    changes = {
        (s.contacts_after - s.contacts_before, s.contacts_before - s.contacts_after)
        for s in samples
    }
    if len(changes) > 1:
        raise ValueError(f"skill '{skill}': demonstrations disagree on the contact change")
    sources = {s.poses for s in samples}
    if len(sources) > 1:
        raise ValueError(
            f"skill '{skill}': some demonstrations hold both objects at its start, some do not"
        )
    added, removed = changes.pop()
    frames = np.concatenate([s.relative for s in samples])
    yaw = frames[:, 3]
    yaw_mean = wrap_half_turn(float(np.arctan2(np.sin(2 * yaw).mean(), np.cos(2 * yaw).mean()) / 2))
    deviations = frames.copy()
    deviations[:, 3] = [wrap_half_turn(v - yaw_mean) for v in yaw]
    mean = frames.mean(axis=0)
    mean[3] = yaw_mean
    spread = np.sqrt(np.mean((deviations - np.r_[mean[:3], 0.0]) ** 2, axis=0))
    tolerance = settings.std_multiple * spread + np.array(settings.floor)
    below = tolerance + np.array([settings.deeper_m, 0.0, 0.0, 0.0])
    return SkillEffect(
        skill=skill,
        child=first.child,
        frame=first.frame,
        expected=tuple(mean),
        below=tuple(below),
        above=tuple(tolerance),
        contact_added=tuple(sorted(added)),
        contact_removed=tuple(sorted(removed)),
        contact_distance_m=float(contact_distance_m),
        spread=tuple(spread),
        demonstrations=len(samples),
        frames=len(frames),
        poses=sources.pop(),
    )


def effects_from_samples(
    samples: list[EffectSample | GraspChangeSample],
    settings: EffectSettings,
    contact_distance_m: float,
) -> list[SkillEffect | GraspChangeEffect]:
    """One effect per skill name, in order of first appearance."""
    by_skill: dict[str, list] = {}
    for s in samples:
        by_skill.setdefault(s.skill, []).append(s)
    out: list[SkillEffect | GraspChangeEffect] = []
    for skill, group in by_skill.items():
        kinds = {type(s) for s in group}
        if len(kinds) > 1:
            raise ValueError(f"skill '{skill}': demonstrations disagree on its objects' number")
        if kinds == {GraspChangeSample}:
            out.append(grasp_change_from_samples(group))
        else:
            out.append(effect_from_samples(group, settings, contact_distance_m))
    return out
