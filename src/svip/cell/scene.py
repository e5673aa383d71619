"""Building the cell's MuJoCo model from the gym-aloha insertion MJCF through mujoco.MjSpec.

Every variant gets a gripper-centre site on each arm. A variant may add the free pole of the
`unsafe` setup, the visual-only pads and the bin that later goals use. Compiled models are
cached per variant (a compiled MjModel is shared; each user makes its own MjData).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import mujoco
import numpy as np

from svip.cell.assets import aloha_mjcf
from svip.cell.cell_config import ARMS, BinSpec, CellConfig, PadSpec, PoleSpec, cell_config


@dataclass(frozen=True)
class SceneVariant:
    """What is added to the insertion scene."""

    pole: bool = False
    pads: bool = False
    bin: bool = False


def _add_gripper_sites(spec: mujoco.MjSpec, cfg: CellConfig) -> None:
    for arm in ARMS:
        body = spec.body(cfg.gripper_body(arm))
        body.add_site(
            name=cfg.site_name(arm),
            pos=list(cfg.centre_offset),
            size=[0.004, 0.004, 0.004],
            rgba=[0.0, 1.0, 0.0, 0.0],
        )


def _add_pole(spec: mujoco.MjSpec, pole: PoleSpec) -> None:
    # The MJCF computes inertia only from geom groups 4-5, so the pole's inertia is explicit.
    # Its centre of mass sits low (a weighted foot): a uniform 0.3 m pole on soft contacts
    # tips over by itself within a second.
    r, h = pole.radius, 2 * pole.half_height
    side = pole.mass * (3 * r * r + h * h) / 12
    body = spec.worldbody.add_body(
        name=pole.body,
        pos=[0.0, 0.5, pole.half_height],
        mass=pole.mass,
        ipos=[0.0, 0.0, pole.com_z],
        inertia=[side, side, pole.mass * r * r / 2],
        explicitinertial=True,
    )
    body.add_freejoint(name=pole.joint)
    body.add_geom(
        name=pole.geom,
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[pole.radius, pole.half_height, 0.0],
        friction=list(pole.friction),
        condim=4,
        rgba=list(pole.rgba),
    )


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


def _add_bin(spec: mujoco.MjSpec, b: BinSpec) -> None:
    body = spec.worldbody.add_body(name="bin", pos=[b.x, b.y, 0.0])
    half_h = b.height / 2
    body.add_geom(
        name="bin/floor",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.0, 0.0, b.wall / 2],
        size=[b.half_x, b.half_y, b.wall / 2],
        rgba=list(b.rgba),
    )
    walls = [
        ([b.half_x - b.wall / 2, 0.0], [b.wall / 2, b.half_y]),
        ([-(b.half_x - b.wall / 2), 0.0], [b.wall / 2, b.half_y]),
        ([0.0, b.half_y - b.wall / 2], [b.half_x, b.wall / 2]),
        ([0.0, -(b.half_y - b.wall / 2)], [b.half_x, b.wall / 2]),
    ]
    for i, (xy, half) in enumerate(walls, start=1):
        body.add_geom(
            name=f"bin/wall-{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[xy[0], xy[1], half_h],
            size=[half[0], half[1], half_h],
            rgba=list(b.rgba),
        )


def build_spec(variant: SceneVariant, cfg: CellConfig | None = None) -> mujoco.MjSpec:
    """The MjSpec of a scene variant (not compiled)."""
    cfg = cfg or cell_config()
    spec = mujoco.MjSpec.from_file(str(aloha_mjcf(cfg.mjcf)))
    # The MJCF's keyframe fixes nq = 30; the start pose comes from cell.yaml instead.
    for key in list(spec.keys):
        spec.delete(key)
    _add_gripper_sites(spec, cfg)
    if variant.pole:
        _add_pole(spec, cfg.pole)
    if variant.pads:
        _add_pads(spec, cfg.pads, cfg.pad_thickness)
    if variant.bin:
        _add_bin(spec, cfg.bin)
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
