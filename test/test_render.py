"""Pictures of the scene (the core of `svip render`)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from PIL import Image

from svip.cell import InsertionCell
from svip.perception import render_png, render_rgb


@pytest.fixture(scope="module")
def scene() -> tuple[mujoco.MjModel, mujoco.MjData]:
    cell = InsertionCell()
    placement = cell.reset("xyh-ood", 3)
    # the peg lies on the right half (x > 0), seen right of centre
    assert placement.pose("peg").x > 0
    return cell.model, cell.data


def red_pixels(image: np.ndarray) -> np.ndarray:
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (r > 120) & (g < 60) & (b < 60)


def test_png_is_written_with_the_size_asked_and_shows_the_scene(scene, tmp_path) -> None:
    model, data = scene
    path = render_png(model, data, "top", tmp_path / "pictures" / "scene.png", 320, 240)
    assert path.is_file()
    with Image.open(path) as picture:
        assert picture.format == "PNG"
        assert picture.size == (320, 240)
        image = np.asarray(picture.convert("RGB"))
    assert image.std() > 20  # not blank
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50
    # The red peg lies right of the image centre as seen from the top camera.
    _rows, cols = np.nonzero(red_pixels(image))
    assert len(cols) > 20
    assert cols.mean() > 160


def test_pictures_larger_than_the_model_buffer(scene) -> None:
    model, data = scene
    buffer = (model.vis.global_.offwidth, model.vis.global_.offheight)
    image = render_rgb(model, data, "angle", 1280, 720)
    assert image.shape == (720, 1280, 3)
    assert image.std() > 20
    assert (model.vis.global_.offwidth, model.vis.global_.offheight) == buffer


def test_bad_requests_are_rejected(scene, tmp_path) -> None:
    model, data = scene
    with pytest.raises(ValueError, match="unknown camera 'roof'"):
        render_png(model, data, "roof", tmp_path / "a.png")
    with pytest.raises(ValueError, match=r"\.png"):
        render_png(model, data, "top", tmp_path / "a.jpg")
    with pytest.raises(ValueError, match="picture size"):
        render_rgb(model, data, "top", 0, 240)
    with pytest.raises(ValueError, match="picture size"):  # beyond any framebuffer
        render_rgb(model, data, "top", 100_000, 240)
    assert not any(tmp_path.iterdir())
