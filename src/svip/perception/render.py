"""Colour pictures of the scene for people (the core of `svip render`)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from svip.files import write_atomic
from svip.perception.camera import camera_id, make_renderer

# The largest picture side: far above any picture asked for (640x480), within every GL's
# framebuffer limit (a 100000-pixel side failed in MuJoCo with a FatalError, not a ValueError).
MAX_PICTURE_SIDE = 4096


def check_picture(model: mujoco.MjModel, camera: str | int, width: int, height: int) -> int:
    """The camera's id; ValueError for an unknown camera or a size outside 1..MAX_PICTURE_SIDE
    pixels a side."""
    cam = camera_id(model, camera)
    if not (0 < width <= MAX_PICTURE_SIDE and 0 < height <= MAX_PICTURE_SIDE):
        raise ValueError(
            f"picture size must be 1..{MAX_PICTURE_SIDE} pixels a side, got {width}x{height}"
        )
    return cam


def render_rgb(
    model: mujoco.MjModel, data: mujoco.MjData, camera: str | int, width: int, height: int
) -> np.ndarray:
    """An (height, width, 3) uint8 colour image of the scene seen from a named MJCF camera.

    `data` must be forward-computed (mj_forward or a physics step).
    """
    cam = check_picture(model, camera, width, height)
    renderer = make_renderer(model, width, height)
    try:
        renderer.update_scene(data, camera=cam)
        return np.asarray(renderer.render(), dtype=np.uint8).copy()
    finally:
        renderer.close()


def render_png(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    camera: str | int,
    path: str | Path,
    width: int = 640,
    height: int = 480,
) -> Path:
    """Write a PNG of the scene seen from `camera` to `path` (folders are made); return the path."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"render_png: the output file must end in .png, got '{path.name}'")
    image = render_rgb(model, data, camera, width, height)
    return write_atomic(path, lambda tmp: Image.fromarray(image, mode="RGB").save(tmp, "PNG"))
