"""The cell's objects as declared once in config/objects.yaml (see that file for the keys).

`ObjectRegistry` offers the declared objects in file order: look-ups by name (`registry["peg"]`,
`names`) and by label (`label_of`, `name_of`), the graspable and the free (jointed) ones. An
`ObjectSpec` is one object's declaration: MJCF body, joint and geoms, label and the patterns that
give geoms that label, resting height, footprint, shape, and, for an object the scene builder
adds, how to build it. Everything that needs an object (the scene builder, the cell, setups,
perception, scene graphs, planning) takes it from a registry built once at the entry point
(`object_registry()`) and passed down.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

from svip.config import ConfigError, config_path, load_yaml, require
from svip.named_registry import NamedRegistry

CONFIG_NAME = "objects.yaml"
# Labels 0-4 are the cell parts (svip.perception.labels.Label); label images are uint8.
FIRST_OBJECT_LABEL = 5
MAX_LABEL = 255
_KEYS = {
    "label",
    "body",
    "joint",
    "geoms",
    "parts",
    "label_patterns",
    "rest_z",
    "shape",
    "footprint_half",
    "graspable",
    "added",
    "yaw_symmetry",
    "copy_of",
}
_ADDED_KEYS = {
    "position",
    "rgba",
    "mass",
    "com_z",
    "friction",
    "wall",
    "inertia",
    "solref",
    "solimp",
    "yaw",
}


@dataclass(frozen=True)
class BoxShape:
    """A box by its half extents along the object's long axis, across it, and up."""

    half_extents: tuple[float, float, float]

    @property
    def footprint_half(self) -> tuple[float, float]:
        return (self.half_extents[0], self.half_extents[1])

    @property
    def half_height(self) -> float:
        return self.half_extents[2]


@dataclass(frozen=True)
class CylinderShape:
    """An upright cylinder."""

    radius: float
    half_height: float

    @property
    def footprint_half(self) -> tuple[float, float]:
        return (self.radius, self.radius)


@dataclass(frozen=True)
class AddedBody:
    """How the scene builder makes an object that the gym-aloha MJCF lacks: where its body
    stands, its colour, and per kind the mass, centre-of-mass height and friction of a free
    cylinder or box (a box may give its inertia and contact softness, as an MJCF geom's
    solref and solimp), the wall thickness of an open box, or the yaw of a fixed solid box
    (None where the kind takes none)."""

    position: tuple[float, float]
    rgba: tuple[float, float, float, float]
    mass: float | None = None
    com_z: float | None = None
    friction: tuple[float, float, float] | None = None
    wall: float | None = None
    inertia: tuple[float, float, float] | None = None  # diagonal; None: a solid body's
    solref: tuple[float, float] | None = None
    solimp: tuple[float, float, float] | None = None
    # a fixed solid box's turn about the vertical (radians; its long axis along world x at 0)
    yaw: float = 0.0


@dataclass(frozen=True)
class ObjectSpec:
    """One declared object (config/objects.yaml)."""

    name: str
    label: int
    body: str
    joint: str | None  # its free joint; None: fixed where the model has it
    geoms: tuple[str, ...]
    parts: Mapping[str, tuple[str, ...]]
    geom_patterns: tuple[str, ...]  # fnmatch globs of the geoms that get its label
    body_patterns: tuple[str, ...]
    rest_z: float
    footprint_half: tuple[float, float]
    shape: BoxShape | CylinderShape
    graspable: bool
    added: AddedBody | None = None
    # n: the object looks the same turned by 360/n degrees about its vertical axis, so a cloud
    # tells its yaw only modulo that turn (a box 2, a cube 4); 0: any turn (an upright cylinder)
    yaw_symmetry: int = 2
    # the declared object this one is a copy of (the same shape): what was learned on that one
    # (its grasp generators) serves this one; None: an object of its own
    copy_of: str | None = None

    @property
    def learned_as(self) -> str:
        """The object whose learned models serve this one: the one it is a copy of, or itself."""
        return self.copy_of or self.name

    @property
    def yaw_period(self) -> float | None:
        """The turn (radians) about the vertical axis that leaves the object looking the same
        (2 pi / yaw_symmetry); None for an object that looks the same at any turn."""
        return None if self.yaw_symmetry == 0 else 2.0 * math.pi / self.yaw_symmetry

    @property
    def free(self) -> bool:
        """Whether it moves (it has a free joint)."""
        return self.joint is not None

    @property
    def is_cylinder(self) -> bool:
        return isinstance(self.shape, CylinderShape)

    def part(self, name: str) -> tuple[str, ...]:
        """The geoms of a named part; a KeyError lists the object's parts."""
        if name not in self.parts:
            known = ", ".join(self.parts) or "none"
            raise KeyError(f"object {self.name!r} has no part {name!r} (parts: {known})")
        return self.parts[name]

    def only_geom(self, part: str | None = None) -> str:
        """The single geom of the object (or of one part); a ValueError if it has several."""
        geoms = self.geoms if part is None else self.part(part)
        if len(geoms) != 1:
            what = self.name if part is None else f"{self.name}'s part {part!r}"
            raise ValueError(f"{what} has {len(geoms)} geoms, expected one: {list(geoms)}")
        return geoms[0]


class ObjectRegistry(NamedRegistry[ObjectSpec]):
    """The declared objects by name, in declaration order; labels are unique."""

    kind = "object"

    def __init__(self, specs: list[ObjectSpec], source: str = CONFIG_NAME) -> None:
        by_name: dict[str, ObjectSpec] = {}
        self._names: dict[int, str] = {}
        for spec in specs:
            if spec.name in by_name:
                raise ConfigError(f"{source}: object {spec.name!r} declared twice")
            if spec.label in self._names:
                raise ConfigError(
                    f"{source}: {spec.name!r} and {self._names[spec.label]!r} "
                    f"both have label {spec.label}"
                )
            by_name[spec.name] = spec
            self._names[spec.label] = spec.name
        for spec in specs:
            original = by_name.get(spec.copy_of) if spec.copy_of else None
            if spec.copy_of and (original is None or original.copy_of):
                raise ConfigError(
                    f"{source} {spec.name}: copy_of {spec.copy_of!r} is not an object declared "
                    "on its own"
                )
            if original is not None and original.shape != spec.shape:
                raise ConfigError(
                    f"{source} {spec.name}: a copy of {spec.copy_of!r} has its shape "
                    f"({original.shape}), not {spec.shape}"
                )
        super().__init__(by_name, source)

    @classmethod
    def from_mapping(cls, raw: Mapping[str, Any], source: str = CONFIG_NAME) -> ObjectRegistry:
        """From the mapping of objects.yaml (object name -> declaration)."""
        if not raw:
            raise ConfigError(f"{source}: no objects declared")
        return cls([_parse_object(str(n), o, source) for n, o in raw.items()], source)

    def label_of(self, name: str) -> int:
        """The label integer of an object; a KeyError lists the declared objects."""
        return self[name].label

    def name_of(self, label: int) -> str:
        """The object of a label integer; a KeyError lists the objects' labels."""
        if int(label) not in self._names:
            known = ", ".join(f"{n} {lab}" for lab, n in self._names.items())
            raise KeyError(f"no object has label {label} ({self.source}: {known})")
        return self._names[int(label)]

    def labels(self) -> dict[str, int]:
        """Object name -> label, in declaration order."""
        return {n: s.label for n, s in self._specs.items()}

    def graspable(self) -> tuple[str, ...]:
        """The objects that skills may move (and perception measures)."""
        return tuple(n for n, s in self._specs.items() if s.graspable)

    def free(self) -> tuple[str, ...]:
        """The objects with a free joint (a setup places them)."""
        return tuple(n for n, s in self._specs.items() if s.free)


def _floats(values: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(values, list | tuple):
        raise ConfigError(f"{where}: expected a list of {n} numbers, got {values!r}")
    out = tuple(float(v) for v in values)
    if len(out) != n:
        raise ConfigError(f"{where}: expected {n} numbers, got {len(out)}")
    return out


def _strings(values: Any, where: str) -> tuple[str, ...]:
    if not isinstance(values, list | tuple) or not values:
        raise ConfigError(f"{where}: expected a non-empty list of names, got {values!r}")
    return tuple(str(v) for v in values)


def _shape(raw: Any, where: str) -> BoxShape | CylinderShape:
    if not isinstance(raw, dict) or len(raw) != 1:
        raise ConfigError(
            f"{where}: expected {{box: [..]}} or {{cylinder: {{radius, half_height}}}}"
        )
    ((kind, value),) = raw.items()
    if kind == "box":
        return BoxShape(_floats(value, 3, f"{where}.box"))  # type: ignore[arg-type]
    if kind == "cylinder":
        if not isinstance(value, dict):
            raise ConfigError(f"{where}.cylinder: expected {{radius: r, half_height: h}}")
        return CylinderShape(
            float(require(value, "radius", f"{where}.cylinder")),
            float(require(value, "half_height", f"{where}.cylinder")),
        )
    raise ConfigError(f"{where}: unknown shape {kind!r} (known: box, cylinder)")


def _added(raw: Any, where: str) -> AddedBody:
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: expected a mapping")
    if unknown := sorted(set(raw) - _ADDED_KEYS):
        raise ConfigError(f"{where}: unknown keys {unknown} (known: {sorted(_ADDED_KEYS)})")
    return AddedBody(
        position=_floats(require(raw, "position", where), 2, f"{where}.position"),  # type: ignore[arg-type]
        rgba=_floats(require(raw, "rgba", where), 4, f"{where}.rgba"),  # type: ignore[arg-type]
        mass=None if "mass" not in raw else float(raw["mass"]),
        com_z=None if "com_z" not in raw else float(raw["com_z"]),
        friction=None
        if "friction" not in raw
        else _floats(raw["friction"], 3, f"{where}.friction"),  # type: ignore[arg-type]
        wall=None if "wall" not in raw else float(raw["wall"]),
        inertia=_optional_floats(raw, "inertia", 3, where),  # type: ignore[arg-type]
        solref=_optional_floats(raw, "solref", 2, where),  # type: ignore[arg-type]
        solimp=_optional_floats(raw, "solimp", 3, where),  # type: ignore[arg-type]
        yaw=float(raw.get("yaw", 0.0)),
    )


def _optional_floats(raw: dict, key: str, n: int, where: str) -> tuple[float, ...] | None:
    return None if key not in raw else _floats(raw[key], n, f"{where}.{key}")


def _parse_object(name: str, raw: Any, source: str) -> ObjectSpec:
    where = f"{source} {name}"
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: expected a mapping of the object's keys")
    if unknown := sorted(set(raw) - _KEYS):
        raise ConfigError(f"{where}: unknown keys {unknown} (known: {sorted(_KEYS)})")
    label = require(raw, "label", where)
    if isinstance(label, bool) or not isinstance(label, int):
        raise ConfigError(f"{where}: label must be an integer, got {label!r}")
    if not FIRST_OBJECT_LABEL <= label <= MAX_LABEL:
        raise ConfigError(
            f"{where}: label {label} outside {FIRST_OBJECT_LABEL}..{MAX_LABEL} "
            f"(0-{FIRST_OBJECT_LABEL - 1} are the cell parts)"
        )
    body = str(require(raw, "body", where))
    geoms = _strings(require(raw, "geoms", where), f"{where}.geoms")
    parts = {str(p): _strings(g, f"{where}.parts.{p}") for p, g in (raw.get("parts") or {}).items()}
    for part, members in parts.items():
        if stray := [g for g in members if g not in geoms]:
            raise ConfigError(f"{where}.parts.{part}: {stray} are not among its geoms")
    patterns = raw.get("label_patterns") or {}
    if unknown := sorted(set(patterns) - {"geoms", "bodies"}):
        raise ConfigError(f"{where}.label_patterns: unknown keys {unknown} (known: geoms, bodies)")
    shape = _shape(require(raw, "shape", where), f"{where}.shape")
    graspable = require(raw, "graspable", where)
    if not isinstance(graspable, bool):
        raise ConfigError(f"{where}: graspable must be true or false, got {graspable!r}")
    footprint = raw.get("footprint_half")
    symmetry = raw.get("yaw_symmetry", _default_yaw_symmetry(shape))
    if isinstance(symmetry, bool) or not isinstance(symmetry, int) or symmetry < 0:
        raise ConfigError(
            f"{where}: yaw_symmetry must be an integer n >= 1 (it looks the same turned by "
            f"360/n degrees) or 0 (any turn), got {symmetry!r}"
        )
    return ObjectSpec(
        name=name,
        label=label,
        body=body,
        joint=None if raw.get("joint") is None else str(raw["joint"]),
        geoms=geoms,
        parts=parts,
        geom_patterns=tuple(str(p) for p in patterns.get("geoms", geoms)),
        body_patterns=tuple(str(p) for p in patterns.get("bodies", [body])),
        rest_z=float(require(raw, "rest_z", where)),
        footprint_half=shape.footprint_half
        if footprint is None
        else _floats(footprint, 2, f"{where}.footprint_half"),  # type: ignore[arg-type]
        shape=shape,
        graspable=graspable,
        added=None if raw.get("added") is None else _added(raw["added"], f"{where}.added"),
        yaw_symmetry=symmetry,
        copy_of=None if raw.get("copy_of") is None else str(raw["copy_of"]),
    )


def _default_yaw_symmetry(shape: BoxShape | CylinderShape) -> int:
    """A cylinder looks the same at any turn (0); a box, whatever its sides, at least after a
    half turn (2): a square box must say 4 itself (yaw_symmetry), as the cube does."""
    return 0 if isinstance(shape, CylinderShape) else 2


def load_object_registry(name: str = CONFIG_NAME) -> ObjectRegistry:
    """The registry of an objects file (config/objects.yaml by default)."""
    return ObjectRegistry.from_mapping(load_yaml(name), str(config_path(name)))


@cache
def object_registry(name: str = CONFIG_NAME) -> ObjectRegistry:
    """The registry of the project's objects, loaded once per file name."""
    return load_object_registry(name)
