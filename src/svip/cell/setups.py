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
from svip.cell.objects import BoxShape, CylinderShape, ObjectRegistry
from svip.cell.tasks import TaskSpec, default_task_name, task_spec
from svip.config import load_yaml, naming_file

STREAMS: tuple[str, ...] = ("demonstrations", "evaluation")
# Mixed into every evaluation seed (any fixed number other than a demonstration seed's stream).
EVALUATION_SALT = 0x5E1F_E7A1


@dataclass(frozen=True)
class ObjectPose:
    """A pose on the table: position (x, y) of the body origin and yaw about world z; for an
    object that does not lie flat (one leaning on a fixture, `lean:`), also the height z of its
    body origin (None: its rest_z) and its pitch and roll, the orientation being
    Rz(yaw) Ry(pitch) Rx(roll)."""

    x: float
    y: float
    yaw: float = 0.0
    z: float | None = None
    pitch: float = 0.0
    roll: float = 0.0

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])

    @property
    def tilted(self) -> bool:
        return self.pitch != 0.0 or self.roll != 0.0

    def quaternion(self) -> np.ndarray:
        """(w, x, y, z) of Rz(yaw) Ry(pitch) Rx(roll) (MuJoCo's order)."""
        half = [0.5 * self.yaw, 0.5 * self.pitch, 0.5 * self.roll]
        cy, sy = math.cos(half[0]), math.sin(half[0])
        cp, sp = math.cos(half[1]), math.sin(half[1])
        cr, sr = math.cos(half[2]), math.sin(half[2])
        return np.array(
            [
                cy * cp * cr + sy * sp * sr,
                cy * cp * sr - sy * sp * cr,
                cy * sp * cr + sy * cp * sr,
                sy * cp * cr - cy * sp * sr,
            ]
        )

    def rotation(self) -> np.ndarray:
        """The 3x3 rotation Rz(yaw) Ry(pitch) Rx(roll)."""
        cy, sy = math.cos(self.yaw), math.sin(self.yaw)
        cp, sp = math.cos(self.pitch), math.sin(self.pitch)
        cr, sr = math.cos(self.roll), math.sin(self.roll)
        rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
        return rz @ ry @ rx


@dataclass(frozen=True)
class Setup:
    """The initial placement of a rollout, identified by (name, seed): object name -> pose, in
    the order the setup lists them."""

    name: str
    seed: int
    objects: Mapping[str, ObjectPose]
    stream: str = "evaluation"
    task: str = field(default_factory=default_task_name)
    # fixed objects (objects.yaml: no joint, `added:`) the setup puts in the scene where the
    # cell's layout has them (its `fixtures:`: the wedge that `tilted` leans an object on)
    fixtures: tuple[str, ...] = ()
    # simulated seconds the cell lets the objects settle after placing them (its `settle_s:`;
    # a leaning object comes to rest on its support), the arms holding the start pose
    settle_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "objects", dict(self.objects))  # its own copy
        object.__setattr__(self, "fixtures", tuple(self.fixtures))

    def __hash__(self) -> int:
        return hash(
            (
                self.name,
                self.seed,
                tuple(self.objects.items()),
                self.stream,
                self.task,
                self.fixtures,
                self.settle_s,
            )
        )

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


# A leaning object's support must touch its bottom face between the point below its centre of
# mass and its far edge, with this fraction of the face's length to spare on both sides: nearer
# the centre it tips back flat, nearer the edge it slips off.
LEAN_MARGIN = 0.1
# A leaning object is placed this much into its support's top edge (metres), so that the
# contact is there when it settles: placed touching exactly, MuJoCo found no contact, and a
# cube at 40 deg (its centre of mass 2.5 mm past its edge on the table, ACT's inertia 0.002)
# took seconds to tip the 0 mm onto it.
LEAN_PRESS_M = 5e-5


def _lean_pose(
    rng: np.random.Generator, obj: str, lean: dict[str, Any], objects: ObjectRegistry, where: str
) -> ObjectPose:
    """A box object leaning on a fixed box (`lean: {support, tilt, along, side}`): one bottom
    edge on the table, its bottom face resting on the support's top edge on `side` (-1 or 1:
    the support's own -y or +y long side), tilted up by `tilt` (radians, drawn) about that edge's
    direction, its centre at `along` (drawn) from the support's middle along the edge. The
    support stands where objects.yaml's `added:` puts it (position, yaw); its top is rest_z
    plus its half height (a solid block's body is at its middle)."""
    support = objects[str(lean["support"])]
    shape, below = objects[obj].shape, support.shape
    if not isinstance(shape, BoxShape) or not isinstance(below, BoxShape):
        raise ValueError(f"{where}: {obj!r} leans on {support.name!r}: both must be boxes")
    if support.free or support.added is None or support.added.wall is not None:
        raise ValueError(
            f"{where}: {obj!r} leans on {support.name!r}, which must be a fixed solid box the "
            "scene builder adds (objects.yaml: no joint, `added:` without `wall`)"
        )
    side = int(lean["side"])
    if side not in (-1, 1):
        raise ValueError(f"{where}: lean.side must be -1 or 1, got {side}")
    tilt = _uniform(rng, lean["tilt"])
    along = _uniform(rng, lean["along"])
    hx, _, hz = shape.half_extents
    top = support.rest_z + below.half_extents[2] - LEAN_PRESS_M
    contact = top / math.sin(tilt)  # from the edge on the table, along the bottom face
    com = hx * math.cos(tilt) - hz * math.sin(tilt)  # the centre of mass beyond that edge
    face = 2.0 * hx
    if not (com / math.cos(tilt) + LEAN_MARGIN * face <= contact <= (1 - LEAN_MARGIN) * face):
        raise ValueError(
            f"{where}: {obj!r} at {math.degrees(tilt):.1f} deg on {support.name!r} (top "
            f"{top:.4f} m) would touch it {contact:.4f} m along its {face:.3f} m face: it would "
            "tip back or slip off (choose the support's height or the tilt range)"
        )
    psi = support.added.yaw
    long_axis = np.array([math.cos(psi), math.sin(psi)])
    across = np.array([-math.sin(psi), math.cos(psi)])
    edge = np.asarray(support.added.position) + side * below.half_extents[1] * across
    edge = edge + along * long_axis
    toward = -side * across  # from the object toward the support, level
    u = -contact * math.cos(tilt) + hx * math.cos(tilt) - hz * math.sin(tilt)
    x, y = edge + u * toward
    z = hx * math.sin(tilt) + hz * math.cos(tilt)
    # its x axis points at the support, raised by the tilt: a pitch of -tilt about its y axis
    return ObjectPose(float(x), float(y), math.atan2(toward[1], toward[0]), z, -tilt)


def _sample_boxed(
    cfg: dict[str, Any], name: str, seed: int, rng: np.random.Generator, objects: ObjectRegistry
) -> dict[str, ObjectPose]:
    """Each object from its own box, in the listed order (or leaning on one of the setup's
    fixtures: `lean:`)."""
    placed: dict[str, ObjectPose] = {}
    where = f"setup {name!r} seed {seed}"
    for obj, box in cfg["objects"].items():
        yaw = box.get("yaw", cfg["yaw"])
        if "lean" in box:
            if str(box["lean"]["support"]) not in cfg.get("fixtures", ()):
                raise ValueError(f"{where}: {obj!r} leans on a fixture the setup does not list")
            placed[obj] = _lean_pose(rng, obj, box["lean"], objects, where)
        elif "clear_of" in box:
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
    for fixture in cfg.get("fixtures", ()):
        if fixture not in objects or objects[fixture].free or objects[fixture].added is None:
            raise ValueError(
                f"{where}: fixture {fixture!r} is not a fixed object the scene builder adds "
                "(objects.yaml: no joint, `added:`)"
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
    fixtures = tuple(str(f) for f in cfg.get("fixtures", ()))
    with naming_file(spec.setups):  # a value of the wrong type in the setups file names it
        poses = SAMPLERS[sampler](cfg, name, int(seed), rng, objects)
        settle_s = float(cfg.get("settle_s", 0.0))
    return Setup(name, int(seed), poses, stream, spec.name, fixtures, settle_s)
