"""Colour pictures of the scene for people (the core of `svip render`)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from svip.perception.camera import camera_id, make_renderer


def render_rgb(
    model: mujoco.MjModel, data: mujoco.MjData, camera: str | int, width: int, height: int
) -> np.ndarray:
    """An (height, width, 3) uint8 colour image of the scene seen from a named MJCF camera.

    `data` must be forward-computed (mj_forward or a physics step).
    """
    cam = camera_id(model, camera)
    if width <= 0 or height <= 0:
        raise ValueError(f"picture size must be positive, got {width}x{height}")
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
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image, mode="RGB").save(path)
    return path
