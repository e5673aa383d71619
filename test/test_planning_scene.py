"""The planning scene's object shapes: a resting object is a box down to the table, a lifted
one keeps the height it was seen with on the table (not a column down to the table)."""

from __future__ import annotations

import numpy as np

from svip.planning.scene import PerceivedObject, PlanningScene

Q = np.array([0, -0.96, 1.16, 0, -0.3, 0, 1, 0, -0.96, 1.16, 0, -0.3, 0, 1.0])


def top_face(centre_z: float, half=(0.06, 0.01, 0.01)) -> np.ndarray:
    """What a camera above sees of a box: its top face."""
    xs, ys = np.meshgrid(np.linspace(-half[0], half[0], 25), np.linspace(-half[1], half[1], 5))
    top = np.full(xs.size, centre_z + half[2])
    return np.column_stack([0.1 + xs.ravel(), 0.5 + ys.ravel(), top])


def peg(centre_z: float, height: float | None = None) -> PerceivedObject:
    cloud = top_face(centre_z)
    centre = np.array([0.1, 0.5, centre_z])
    return PerceivedObject("peg", cloud, centre, 0.0, np.array([0.06, 0.01, 0.01]), height)


def bottom(obj: PerceivedObject) -> float:
    shape = obj.shape()  # a box's size ends with its half-height, a cylinder's (r, half-height)
    return float(shape.position[2] - shape.size[-1])


def test_resting_object_reaches_down_to_the_table() -> None:
    on_table = peg(0.01)
    assert on_table.resting
    assert bottom(on_table) < 0.0
    scene = PlanningScene(Q, {"peg": on_table})
    assert abs(scene.heights()["peg"] - 0.02) < 1e-9


def test_lifted_object_keeps_its_height() -> None:
    lifted = peg(0.15)
    assert not lifted.resting
    # never seen resting: the hidden depth is taken as the object's narrowest width
    assert 0.12 < bottom(lifted) < 0.145
    known = PlanningScene(Q, {"peg": lifted}).with_heights({"peg": 0.02}).objects["peg"]
    assert known.height == 0.02
    assert abs(bottom(known) - (0.16 - 0.02 - 0.005)) < 1e-6  # top - height - fit margin
    assert PlanningScene(Q, {"peg": lifted}).heights() == {}


def test_a_pole_stood_on_a_table_measured_off_its_height_reaches_down_to_the_table() -> None:
    """Seen from above, a 30 cm pole shows its top 8 cm; perception stood its box on the
    table plane it measured 2 mm up (the camera's calibration error). Its collision shape is
    the whole pole, not the visible stub (which let SafeBiOp pass a skill through its foot)."""
    rng = np.random.default_rng(0)
    angle, r = rng.uniform(-np.pi, np.pi, 60), rng.uniform(0.0, 0.0175, 60)
    cloud = np.column_stack([0.03 * np.ones(60), 0.46 * np.ones(60), rng.uniform(0.22, 0.3, 60)])
    cloud[:, 0] += r * np.cos(angle)
    cloud[:, 1] += r * np.sin(angle)
    for table in (0.0, 0.002, -0.003):
        half = np.array([0.016, 0.014, (0.3 - table) / 2])
        centre = np.array([0.03, 0.46, table + half[2]])
        pole = PerceivedObject("pole", cloud, centre, 0.0, half)
        assert not pole.resting and pole.standing and pole.floor() == 0.0
        assert bottom(pole) <= 0.0 and pole.shape().kind == "cylinder"
    lifted = PerceivedObject(  # held: perception's box spans its visible points only
        "pole", cloud, np.array([0.03, 0.46, 0.26]), 0.0, np.array([0.016, 0.014, 0.04])
    )
    assert not lifted.standing and bottom(lifted) > 0.15
