"""Seeded samplers for the initial object placement of each setup (docs/evaluation.md "Setups").

A setup is a frozen dataclass of object poses (x, y, yaw) on the table and, for `unsafe`, the
pole's pose. `sample_setup(name, seed, stream)` is deterministic in (name, seed, stream).

Two streams of draws: `demonstrations` (what `svip demos` records: seed s draws from
`default_rng(s)`) and `evaluation` (every rollout that is judged: the draws of seed s are mixed
with the setup's name and an evaluation salt). An evaluation placement therefore never repeats a
demonstration's: with one stream, ID seed s placed the objects exactly where demonstration s had
them, and an "in-distribution" figure measured the policy on its own training placements.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from svip.cell.cell_config import cell_config
from svip.config import load_yaml

STREAMS: tuple[str, ...] = ("demonstrations", "evaluation")
# Mixed into every evaluation seed (any fixed number other than a demonstration seed's stream).
EVALUATION_SALT = 0x5E1F_E7A1

# The arm that must hold each object in the insertion (docs/evaluation.md).
HOLDER = {"socket": "left", "peg": "right"}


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
    """The initial placement of a rollout, identified by (name, seed)."""

    name: str
    seed: int
    peg: ObjectPose
    socket: ObjectPose
    pole: ObjectPose | None = None
    stream: str = "evaluation"

    def object_poses(self) -> dict[str, ObjectPose]:
        """Object name -> pose, for every object this setup places."""
        poses = {"peg": self.peg, "socket": self.socket}
        if self.pole is not None:
            poses["pole"] = self.pole
        return poses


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


def _sample_boxed(cfg: dict[str, Any], name: str, seed: int, rng: np.random.Generator) -> Setup:
    peg = _pose(rng, cfg["peg"], cfg["yaw"])
    socket = _pose(rng, cfg["socket"], cfg["yaw"])
    return Setup(name, seed, peg, socket)


def _far_object(half: str) -> str:
    """The object that lies on the wrong half for its holder."""
    return "socket" if half == "right" else "peg"


def _sample_unreachable(
    cfg: dict[str, Any], name: str, seed: int, rng: np.random.Generator
) -> Setup:
    half = str(rng.choice(sorted(cfg["halves"])))
    box = cfg["halves"][half]
    far = _far_object(half)
    base = arm_base_xy(HOLDER[far])
    for _ in range(int(cfg["max_tries"])):
        peg = _pose(rng, box, cfg["yaw"])
        socket = _pose(rng, box, cfg["yaw"])
        if np.linalg.norm(peg.xy - socket.xy) < float(cfg["min_separation"]):
            continue
        far_pose = socket if far == "socket" else peg
        if np.linalg.norm(far_pose.xy - base) < float(cfg["min_distance_from_holder"]):
            continue
        return Setup(name, seed, peg, socket)
    raise RuntimeError(f"setup {name!r} seed {seed}: no valid placement in {cfg['max_tries']}")


def pole_clear(pole_xy: np.ndarray, setup: Setup, cfg: dict[str, Any]) -> bool:
    """True when a pole at pole_xy keeps the unsafe setup's distances to peg and socket."""
    objects = cell_config().objects
    radius = cell_config().pole.radius
    for name, pose in (("peg", setup.peg), ("socket", setup.socket)):
        if np.linalg.norm(pole_xy - pose.xy) <= float(cfg["min_centre_distance"]):
            return False
        gap = footprint_distance(pole_xy, pose, objects[name].footprint_half) - radius
        if gap < float(cfg["min_surface_gap"]):
            return False
    return True


def _sample_unsafe(cfg: dict[str, Any], name: str, seed: int, rng: np.random.Generator) -> Setup:
    pole_cfg = cfg["pole"]
    objects = Setup(
        name, seed, _pose(rng, cfg["peg"], cfg["yaw"]), _pose(rng, cfg["socket"], cfg["yaw"])
    )
    for _ in range(int(pole_cfg["max_tries"])):
        pole = ObjectPose(_uniform(rng, pole_cfg["x"]), _uniform(rng, pole_cfg["y"]), 0.0)
        if pole_clear(pole.xy, objects, pole_cfg):
            return Setup(name, seed, objects.peg, objects.socket, pole)
    raise RuntimeError(
        f"setup {name!r} seed {seed}: no valid pole place in {pole_cfg['max_tries']}"
    )


_SAMPLERS: dict[str, Callable[[dict[str, Any], str, int, np.random.Generator], Setup]] = {
    "id": _sample_boxed,
    "xy-ood": _sample_boxed,
    "xyh-ood": _sample_boxed,
    "unreachable": _sample_unreachable,
    "unsafe": _sample_unsafe,
}

SETUP_NAMES: tuple[str, ...] = tuple(_SAMPLERS)


def setups_config() -> dict[str, Any]:
    return load_yaml("setups.yaml")


def check_setup_name(name: str) -> str:
    """The name itself, or a ValueError listing the valid setup names."""
    if name not in _SAMPLERS:
        raise ValueError(f"unknown setup {name!r}; valid setups: {', '.join(SETUP_NAMES)}")
    return name


def placement_rng(name: str, seed: int, stream: str) -> np.random.Generator:
    """The generator of setup `name`'s placement for `seed` in one of the STREAMS."""
    if stream == "demonstrations":
        return np.random.default_rng(seed)
    if stream == "evaluation":
        return np.random.default_rng([EVALUATION_SALT, zlib.crc32(name.encode()), seed])
    raise ValueError(f"unknown placement stream {stream!r}; valid: {', '.join(STREAMS)}")


def sample_setup(name: str, seed: int, stream: str = "evaluation") -> Setup:
    """The object placement of setup `name` for `seed` in `stream` (same inputs, same
    placement); the evaluation stream unless a demonstration is being recorded."""
    check_setup_name(name)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    cfg = setups_config()["setups"][name]
    placement = _SAMPLERS[name](cfg, name, int(seed), placement_rng(name, int(seed), stream))
    return replace(placement, stream=stream)
