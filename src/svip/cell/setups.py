"""Seeded samplers for the initial object placement of each setup (docs/evaluation.md "Setups").

Setups are per task: each task of config/tasks.yaml names its setups file (the insertion's is
config/setups.yaml), and a setup's name is looked up among its task's. A setup is a frozen
dataclass of the poses (x, y, yaw) on the table of the objects it places, in the order its file
lists them (the objects are declared in config/objects.yaml and must be among the task's).
`sample_setup(name, seed, stream, task)` is deterministic in (name, seed, stream, task). A
setup's `sampler:` picks how its objects are drawn (SAMPLERS; default `boxed`).

Two streams of draws: `demonstrations` (what `svip demos` records: seed s draws from
`default_rng(s)`) and `evaluation` (every rollout that is judged: the draws of seed s are mixed
with the setup's name and an evaluation salt). An evaluation placement therefore never repeats a
demonstration's: with one stream, ID seed s placed the objects exactly where demonstration s had
them, and an "in-distribution" figure measured the policy on its own training placements.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from svip.cell.cell_config import cell_config
from svip.cell.objects import CylinderShape, ObjectRegistry
from svip.cell.tasks import TaskSpec, default_task_name, task_spec
from svip.config import load_yaml, naming_file

STREAMS: tuple[str, ...] = ("demonstrations", "evaluation")
# Mixed into every evaluation seed (any fixed number other than a demonstration seed's stream).
EVALUATION_SALT = 0x5E1F_E7A1


@dataclass(frozen=True)
class ObjectPose:
    """A pose on the table: position (x, y) of the body origin and yaw about world z."""

    x: float
    y: float
    yaw: float = 0.0

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])


@dataclass(frozen=True)
class Setup:
    """The initial placement of a rollout, identified by (name, seed): object name -> pose, in
    the order the setup lists them."""

    name: str
    seed: int
    objects: Mapping[str, ObjectPose]
    stream: str = "evaluation"
    task: str = field(default_factory=default_task_name)

    def __post_init__(self) -> None:
        object.__setattr__(self, "objects", dict(self.objects))  # its own copy

    def __hash__(self) -> int:
        return hash((self.name, self.seed, tuple(self.objects.items()), self.stream, self.task))

    def pose(self, name: str) -> ObjectPose:
        """The pose of one object; a KeyError names the objects this setup places."""
        if name not in self.objects:
            raise KeyError(
                f"setup {self.name!r} places no {name!r}; it places: {', '.join(self.objects)}"
            )
        return self.objects[name]

    def object_poses(self) -> dict[str, ObjectPose]:
        """Object name -> pose, for every object this setup places (a copy)."""
        return dict(self.objects)


def _uniform(rng: np.random.Generator, bounds: list[float]) -> float:
    low, high = float(bounds[0]), float(bounds[1])
    return low if low == high else float(rng.uniform(low, high))


def _pose(rng: np.random.Generator, box: dict[str, Any], yaw: list[float]) -> ObjectPose:
    x = _uniform(rng, box["x"])
    y = _uniform(rng, box["y"])
    return ObjectPose(x, y, _uniform(rng, yaw))


def footprint_distance(point: np.ndarray, pose: ObjectPose, half: tuple[float, float]) -> float:
    """xy distance from a point to an object's rectangular footprint (0 inside it)."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    d = np.asarray(point, dtype=float) - pose.xy
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    outside = np.maximum(np.abs(local) - np.asarray(half), 0.0)
    return float(np.linalg.norm(outside))


def arm_base_xy(arm: str) -> np.ndarray:
    """xy of an arm's base in the world (table) frame, from the model."""
    from svip.cell.scene import build_model

    model = build_model()
    return np.array(model.body(cell_config().base_body(arm)).pos[:2], dtype=float)


def _clear(
    candidate: ObjectPose,
    radius: float,
    placed: Mapping[str, ObjectPose],
    cfg: dict[str, Any],
    objects: ObjectRegistry,
) -> bool:
    """True when an upright cylinder of `radius` at the candidate keeps its distances (centre
    to centre, and its surface to each footprint) to the objects of cfg's `clear_of`."""
    for name in cfg["clear_of"]:
        pose = placed[name]
        if np.linalg.norm(candidate.xy - pose.xy) <= float(cfg["min_centre_distance"]):
            return False
        gap = footprint_distance(candidate.xy, pose, objects[name].footprint_half) - radius
        if gap < float(cfg["min_surface_gap"]):
            return False
    return True


def _clear_pose(
    rng: np.random.Generator,
    name: str,
    box: dict[str, Any],
    yaw: list[float],
    placed: Mapping[str, ObjectPose],
    objects: ObjectRegistry,
    where: str,
) -> ObjectPose:
    """A pose drawn again until it is clear of the objects placed before (the unsafe pole)."""
    shape = objects[name].shape
    if not isinstance(shape, CylinderShape):
        raise ValueError(f"{where}: clear_of needs an upright cylinder; {name!r} is not one")
    if missing := [o for o in box["clear_of"] if o not in placed]:
        raise ValueError(f"{where}: {name!r} must be clear of {missing}, not placed before it")
    for _ in range(int(box["max_tries"])):
        candidate = _pose(rng, box, yaw)
        if _clear(candidate, shape.radius, placed, box, objects):
            return candidate
    raise RuntimeError(f"{where}: no valid place for {name!r} in {box['max_tries']}")


def _sample_boxed(
    cfg: dict[str, Any], name: str, seed: int, rng: np.random.Generator, objects: ObjectRegistry
) -> dict[str, ObjectPose]:
    """Each object from its own box, in the listed order."""
    placed: dict[str, ObjectPose] = {}
    where = f"setup {name!r} seed {seed}"
    for obj, box in cfg["objects"].items():
        yaw = box.get("yaw", cfg["yaw"])
        if "clear_of" in box:
            placed[obj] = _clear_pose(rng, obj, box, yaw, placed, objects, where)
        else:
            placed[obj] = _pose(rng, box, yaw)
    return placed


def _sample_unreachable(
    cfg: dict[str, Any], name: str, seed: int, rng: np.random.Generator, objects: ObjectRegistry
) -> dict[str, ObjectPose]:
    """All objects on one half; the one whose holder is the other arm out of that arm's reach."""
    half = str(rng.choice(sorted(cfg["halves"])))
    box = cfg["halves"][half]
    holders = cfg["holders"]
    # the halves are named after the arm on their side: the far object is the other arm's
    far = next(o for o in cfg["objects"] if holders[o] != half)
    base = arm_base_xy(holders[far])
    for _ in range(int(cfg["max_tries"])):
        placed = {obj: _pose(rng, box, cfg["yaw"]) for obj in cfg["objects"]}
        poses = list(placed.values())
        if any(
            np.linalg.norm(a.xy - b.xy) < float(cfg["min_separation"])
            for i, a in enumerate(poses)
            for b in poses[i + 1 :]
        ):
            continue
        if np.linalg.norm(placed[far].xy - base) < float(cfg["min_distance_from_holder"]):
            continue
        return placed
    raise RuntimeError(f"setup {name!r} seed {seed}: no valid placement in {cfg['max_tries']}")


def _sample_scattered(
    cfg: dict[str, Any], name: str, seed: int, rng: np.random.Generator, objects: ObjectRegistry
) -> dict[str, ObjectPose]:
    """Objects in the listed order, each from its own box (keys x, y) or else the setup's `area`,
    outside every box of `keep_out`, every one's centre at least `min_separation` from those
    placed before it (all drawn again after `max_tries` draws of one object, up to `max_tries`
    times)."""
    gap = float(cfg["min_separation"])
    tries = int(cfg["max_tries"])
    keep_out = [
        (tuple(map(float, k["x"])), tuple(map(float, k["y"]))) for k in cfg.get("keep_out", ())
    ]

    def allowed(pose: ObjectPose) -> bool:
        return not any(x[0] <= pose.x <= x[1] and y[0] <= pose.y <= y[1] for x, y in keep_out)

    for _ in range(tries):
        placed: dict[str, ObjectPose] = {}
        for obj, own in cfg["objects"].items():
            box = {**cfg["area"], **(own or {})}
            for _ in range(tries):
                pose = _pose(rng, box, box.get("yaw", cfg["yaw"]))
                if not allowed(pose):
                    continue
                if all(np.linalg.norm(pose.xy - p.xy) >= gap for p in placed.values()):
                    placed[obj] = pose
                    break
            else:
                break
        else:
            return placed
    raise RuntimeError(f"setup {name!r} seed {seed}: no valid placement in {tries} tries")


_Sampler = Callable[
    [dict[str, Any], str, int, np.random.Generator, ObjectRegistry], dict[str, ObjectPose]
]
# A setup's `sampler:` -> how its objects are drawn (default: each from its own box).
SAMPLERS: dict[str, _Sampler] = {
    "boxed": _sample_boxed,
    "unreachable": _sample_unreachable,
    "scattered": _sample_scattered,
}


def setups_config(task: str | None = None) -> dict[str, Any]:
    """The mapping of a task's setups file (None: the default task's)."""
    return load_yaml(task_spec(task).setups)


def setup_names(task: str | None = None) -> tuple[str, ...]:
    """The setups of a task, in file order (None: the default task)."""
    return tuple(setups_config(task)["setups"])


# The default task's (the insertion's) setups.
SETUP_NAMES: tuple[str, ...] = setup_names()


def split_setup_name(name: str) -> tuple[str, int | None]:
    """A setup name and its object count: `table-to-bin:5` -> ('table-to-bin', 5), a plain name
    -> (name, None). The count is part of the name so that it travels wherever a setup name
    does (a trial's JSON, the bridge's reset_cell)."""
    base, sep, count = str(name).partition(":")
    if not sep:
        return base, None
    if not count.isdigit():
        raise ValueError(f"setup {name!r}: the count after ':' must be a positive integer")
    return base, int(count)


def setup_entry(name: str, task: str | None = None) -> dict[str, Any]:
    """The setups file's entry of a setup name (a count in the name keeps the first that many of
    its objects; see split_setup_name); a ValueError for an unknown name or a bad count."""
    check_setup_name(name, task)
    base, count = split_setup_name(name)
    entry = dict(setups_config(task)["setups"][base])
    bounds = entry.get("counts")
    if bounds is None:
        return entry
    count = int(bounds[0]) if count is None else count  # checked by check_setup_name
    listed = entry["objects"]
    entry["objects"] = {o: listed[o] for o in list(listed)[:count]}
    return entry


def setup_objects(name: str, task: str | None = None) -> tuple[str, ...]:
    """The names of the objects a setup places (what an operator knows is on the table, not
    where), in its file's order."""
    return tuple(setup_entry(name, task)["objects"])


def setup_goal(name: str, task: str | None = None) -> str | None:
    """The goal a setup brings (its `goal:`, or `goal_each:` written for each object it
    places, `{object}` standing for the object), or None."""
    entry = setup_entry(name, task)
    if "goal_each" in entry:
        each = [str(entry["goal_each"]).format(object=o) for o in entry["objects"]]
        return each[0] if len(each) == 1 else f"(and {' '.join(each)})"
    goal = entry.get("goal")
    return None if goal is None else str(goal)


def setup_regions(name: str, task: str | None = None) -> tuple[str, ...]:
    """The named regions a setup brings (its `regions:`, each NAME:X,Y,HALF_X,HALF_Y as
    `svip eval --region` writes one: a pad its goal names), in its file's order. The text
    travels as it is to the node graph's referee and monitor, as --region's does."""
    return tuple(str(r) for r in setup_entry(name, task).get("regions", ()))


def check_setup_name(name: str, task: str | None = None) -> str:
    """The name itself, or a ValueError listing the valid setup names of the task."""
    names = setup_names(task)
    base, count = split_setup_name(name)
    if base not in names:
        spec = task_spec(task)
        raise ValueError(
            f"unknown setup {name!r} of task {spec.name!r}; valid setups: {', '.join(names)}"
        )
    bounds = setups_config(task)["setups"][base].get("counts")
    if count is not None and bounds is None:
        raise ValueError(f"setup {base!r} has a fixed set of objects: no count ({name!r})")
    if count is not None and not int(bounds[0]) <= count <= int(bounds[1]):
        raise ValueError(f"setup {base!r} places {bounds[0]} to {bounds[1]} objects, not {count}")
    return name


def placement_rng(name: str, seed: int, stream: str) -> np.random.Generator:
    """The generator of setup `name`'s placement for `seed` in one of the STREAMS."""
    if stream == "demonstrations":
        return np.random.default_rng(seed)
    if stream == "evaluation":
        return np.random.default_rng([EVALUATION_SALT, zlib.crc32(name.encode()), seed])
    raise ValueError(f"unknown placement stream {stream!r}; valid: {', '.join(STREAMS)}")


def _checked_objects(cfg: dict[str, Any], name: str, spec: TaskSpec, objects: ObjectRegistry):
    where = f"{spec.setups} {name}"
    if unknown := [o for o in cfg["objects"] if o not in objects]:
        raise ValueError(
            f"{where}: undeclared objects {unknown}; objects.yaml declares {', '.join(objects)}"
        )
    if foreign := [o for o in cfg["objects"] if o not in spec.objects]:
        raise ValueError(
            f"{where}: objects {foreign} are not task {spec.name!r}'s "
            f"(tasks.yaml: {', '.join(spec.objects)})"
        )


def sample_setup(
    name: str, seed: int, stream: str = "evaluation", task: str | None = None
) -> Setup:
    """The object placement of setup `name` of `task` (None: the default task) for `seed` in
    `stream` (same inputs, same placement); the evaluation stream unless a demonstration is
    being recorded."""
    spec = task_spec(task)
    cfg = setup_entry(name, spec.name)  # checks the name first
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if "counts" in cfg:  # one name per count: table-to-bin is table-to-bin:3, drawn as that
        name = f"{split_setup_name(name)[0]}:{len(cfg['objects'])}"
    objects = cell_config().objects
    _checked_objects(cfg, name, spec, objects)
    sampler = str(cfg.get("sampler", "boxed"))
    if sampler not in SAMPLERS:
        raise ValueError(
            f"{spec.setups} {name}: unknown sampler {sampler!r} (known: {', '.join(SAMPLERS)})"
        )
    rng = placement_rng(name, int(seed), stream)
    with naming_file(spec.setups):  # a value of the wrong type in the setups file names it
        poses = SAMPLERS[sampler](cfg, name, int(seed), rng, objects)
    return Setup(name, int(seed), poses, stream, spec.name)
