"""Building the cell's MuJoCo model from a task's gym-aloha MJCF through mujoco.MjSpec.

Every variant gets a gripper-centre site on each arm. A variant may add objects that the MJCF
lacks (config/objects.yaml entries with `added:`, such as the free pole of the `unsafe` setup and
the bin that later goals use) and the visual-only pads. Compiled models are cached per variant
(a compiled MjModel is shared; each user makes its own MjData).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import mujoco
import numpy as np

from svip.cell.assets import aloha_mjcf
from svip.cell.cell_config import ARMS, CellConfig, PadSpec, cell_config
from svip.cell.objects import BoxShape, CylinderShape, ObjectSpec
from svip.cell.tasks import task_spec


@dataclass(frozen=True)
class SceneVariant:
    """A task's MJCF (config/tasks.yaml `mjcf`; None: the default task's) and what is added to
    it: the named objects (each declared with `added:`), and the pads. The names are kept
    sorted, so that one set of objects is one variant."""

    objects: tuple[str, ...] = field(default=())
    pads: bool = False
    mjcf: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "objects", tuple(sorted(set(self.objects))))
        if self.mjcf is None:  # one variant, one cache entry, whether named or defaulted
            object.__setattr__(self, "mjcf", task_spec().mjcf)


def _add_gripper_sites(spec: mujoco.MjSpec, cfg: CellConfig) -> None:
    for arm in ARMS:
        body = spec.body(cfg.gripper_body(arm))
        body.add_site(
            name=cfg.site_name(arm),
            pos=list(cfg.centre_offset),
            size=[0.004, 0.004, 0.004],
            rgba=[0.0, 1.0, 0.0, 0.0],
        )


def _add_free_cylinder(spec: mujoco.MjSpec, obj: ObjectSpec, shape: CylinderShape) -> None:
    # The MJCF computes inertia only from geom groups 4-5, so the inertia is explicit. The
    # centre of mass may sit low (the pole's weighted foot): a uniform 0.3 m pole on soft
    # contacts tips over by itself within a second.
    added = obj.added
    assert added is not None
    if added.mass is None or added.com_z is None or added.friction is None or obj.joint is None:
        raise ValueError(
            f"object {obj.name!r}: a cylinder the scene builder adds needs a joint and "
            "added.mass, added.com_z and added.friction"
        )
    r, h = shape.radius, 2 * shape.half_height
    side = added.mass * (3 * r * r + h * h) / 12
    body = spec.worldbody.add_body(
        name=obj.body,
        pos=[*added.position, obj.rest_z],
        mass=added.mass,
        ipos=[0.0, 0.0, added.com_z],
        inertia=[side, side, added.mass * r * r / 2],
        explicitinertial=True,
    )
    body.add_freejoint(name=obj.joint)
    body.add_geom(
        name=obj.only_geom(),
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[shape.radius, shape.half_height, 0.0],
        friction=list(added.friction),
        condim=4,
        rgba=list(added.rgba),
    )


def _add_free_box(spec: mujoco.MjSpec, obj: ObjectSpec, shape: BoxShape) -> None:
    """A free box (the handoff's cube in another task's scene), one geom."""
    added = obj.added
    assert added is not None
    if added.mass is None or added.friction is None or obj.joint is None:
        raise ValueError(
            f"object {obj.name!r}: a free box the scene builder adds needs a joint and "
            "added.mass and added.friction"
        )
    hx, hy, hz = shape.half_extents
    m = added.mass
    solid = (m * (hy * hy + hz * hz) / 3, m * (hx * hx + hz * hz) / 3, m * (hx * hx + hy * hy) / 3)
    body = spec.worldbody.add_body(
        name=obj.body,
        pos=[*added.position, obj.rest_z],
        mass=m,
        ipos=[0.0, 0.0, added.com_z or 0.0],
        inertia=list(added.inertia or solid),
        explicitinertial=True,
    )
    body.add_freejoint(name=obj.joint)
    geom = body.add_geom(
        name=obj.only_geom(),
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, hz],
        friction=list(added.friction),
        condim=4,
        rgba=list(added.rgba),
    )
    if added.solref is not None:
        geom.solref = list(added.solref)
    if added.solimp is not None:
        geom.solimp = [*added.solimp, 0.5, 2.0]  # dmin, dmax, width; midpoint, power as MuJoCo


def _add_pads(spec: mujoco.MjSpec, pads: tuple[PadSpec, ...], thickness: float) -> None:
    for pad in pads:
        spec.worldbody.add_geom(
            name=f"pad/{pad.name}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[pad.x, pad.y, thickness / 2],
            size=[pad.half_x, pad.half_y, thickness / 2],
            rgba=list(pad.rgba),
            contype=0,
            conaffinity=0,
        )


def _add_open_box(spec: mujoco.MjSpec, obj: ObjectSpec, shape: BoxShape) -> None:
    """A fixed open box: a floor and four walls (geoms "<name>/floor", "<name>/wall-1..4")."""
    added = obj.added
    assert added is not None
    if added.wall is None or obj.joint is not None or added.yaw != 0.0:
        raise ValueError(
            f"object {obj.name!r}: a box the scene builder adds with walls is a fixed open box "
            "(added.wall, no joint, no yaw)"
        )
    half_x, half_y, half_h = shape.half_extents
    wall = added.wall
    names = (f"{obj.name}/floor", *(f"{obj.name}/wall-{i}" for i in range(1, 5)))
    if tuple(obj.geoms) != names:
        raise ValueError(f"object {obj.name!r}: an open box's geoms are {list(names)}")
    body = spec.worldbody.add_body(name=obj.body, pos=[*added.position, obj.rest_z])
    body.add_geom(
        name=names[0],
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.0, 0.0, wall / 2],
        size=[half_x, half_y, wall / 2],
        rgba=list(added.rgba),
    )
    walls = [
        ([half_x - wall / 2, 0.0], [wall / 2, half_y]),
        ([-(half_x - wall / 2), 0.0], [wall / 2, half_y]),
        ([0.0, half_y - wall / 2], [half_x, wall / 2]),
        ([0.0, -(half_y - wall / 2)], [half_x, wall / 2]),
    ]
    for name, (xy, half) in zip(names[1:], walls, strict=True):
        body.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[xy[0], xy[1], half_h],
            size=[half[0], half[1], half_h],
            rgba=list(added.rgba),
        )


def _add_fixed_block(spec: mujoco.MjSpec, obj: ObjectSpec, shape: BoxShape) -> None:
    """A fixed solid box (a wedge that a setup leans an object on), one geom, its body at its
    middle (rest_z: its half height), turned by added.yaw about the vertical."""
    added = obj.added
    assert added is not None
    body = spec.worldbody.add_body(
        name=obj.body,
        pos=[*added.position, obj.rest_z],
        quat=[np.cos(added.yaw / 2), 0.0, 0.0, np.sin(added.yaw / 2)],
    )
    geom = body.add_geom(
        name=obj.only_geom(),
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(shape.half_extents),
        condim=4,
        rgba=list(added.rgba),
    )
    if added.friction is not None:
        geom.friction = list(added.friction)


def _add_object(spec: mujoco.MjSpec, obj: ObjectSpec) -> None:
    """Add an object the MJCF lacks, as its declaration's `added:` says."""
    if obj.added is None:
        raise ValueError(
            f"object {obj.name!r} is in the MJCF (no `added:` in objects.yaml); "
            "a scene variant adds only objects declared with `added:`"
        )
    if isinstance(obj.shape, CylinderShape):
        _add_free_cylinder(spec, obj, obj.shape)
    elif obj.free:
        _add_free_box(spec, obj, obj.shape)
    elif obj.added.wall is None:
        _add_fixed_block(spec, obj, obj.shape)
    else:
        _add_open_box(spec, obj, obj.shape)


@cache
def mjcf_bodies(mjcf: str) -> frozenset[str]:
    """The body names of a gym-aloha MJCF as shipped (an object declared with `added:` that the
    MJCF has already, the cube in the Transfer Cube scene, is the MJCF's own there)."""
    spec = mujoco.MjSpec.from_file(str(aloha_mjcf(mjcf)))
    return frozenset(b.name for b in spec.bodies)


def build_spec(variant: SceneVariant, cfg: CellConfig | None = None) -> mujoco.MjSpec:
    """The MjSpec of a scene variant (not compiled)."""
    cfg = cfg or cell_config()
    assert variant.mjcf is not None  # set by SceneVariant
    spec = mujoco.MjSpec.from_file(str(aloha_mjcf(variant.mjcf)))
    # The MJCF's keyframe fixes nq = 30; the start pose comes from cell.yaml instead.
    for key in list(spec.keys):
        spec.delete(key)
    _add_gripper_sites(spec, cfg)
    unknown = [n for n in variant.objects if n not in cfg.objects]
    if unknown:
        raise ValueError(f"scene variant: unknown objects {unknown}; declared: {list(cfg.objects)}")
    for name in cfg.objects:  # in declaration order
        if name in variant.objects:
            _add_object(spec, cfg.objects[name])
    if variant.pads:
        _add_pads(spec, cfg.pads, cfg.pad_thickness)
    return spec


@cache
def build_model(variant: SceneVariant | None = None) -> mujoco.MjModel:
    """The compiled model of a scene variant (default: the plain scene), compiled once."""
    if variant is None:
        return build_model(SceneVariant())
    cfg = cell_config()
    model = build_spec(variant, cfg).compile()
    if not np.isclose(model.opt.timestep, cfg.timestep):
        raise ValueError(
            f"cell.yaml control.timestep {cfg.timestep} differs from the model's "
            f"{model.opt.timestep}"
        )
    return model
