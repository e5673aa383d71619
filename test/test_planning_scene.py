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


def leaning_top(lean_deg: float, yaw: float = 0.4) -> tuple[np.ndarray, np.ndarray]:
    """The top face of a 12 cm peg whose +x end is raised by `lean_deg`, its low end on the
    table, as a camera above sees it, with a patch of flat points at its top's height over
    its lower half (what the hidden-part completion and a mask bled onto the support add);
    and its centre."""
    lean = np.radians(lean_deg)
    along = np.linspace(-0.06, 0.06, 41)
    across = np.linspace(-0.01, 0.01, 5)
    s, t = (a.ravel() for a in np.meshgrid(along, across))
    centre_z = 0.06 * np.sin(lean) + 0.01 * np.cos(lean)
    z = centre_z + s * np.sin(lean) + 0.01 * np.cos(lean)
    flat_s, flat_t = (a.ravel() for a in np.meshgrid(along[:15], across))
    s, t = np.concatenate([s * np.cos(lean), flat_s]), np.concatenate([t, flat_t])
    z = np.concatenate([z, np.full(flat_s.size, 0.03)])
    c, n = np.cos(yaw), np.sin(yaw)
    cloud = np.column_stack([0.1 + c * s - n * t, 0.5 + n * s + c * t, z])
    return cloud, np.array([0.1, 0.5, centre_z])


def test_a_leaning_pegs_frame_is_tilted_by_its_top_face_a_flat_ones_is_not() -> None:
    """A resting elongated object's lean is read from the top of its cloud along its axis
    (clouds.tilt, min 8 deg), despite flat points over a third of it; its pose value then
    has six numbers and its frame's x rises as the peg does. One lying flat keeps the upright
    four-number pose; a cube (no long axis) is never read leaning."""
    from svip.planning.scene import pose_matrix

    for lean_deg in (20.0, 30.0):
        cloud, centre = leaning_top(lean_deg)
        leaning = PerceivedObject("peg", cloud, centre, 0.4, np.array([0.05, 0.01, 0.03]))
        assert leaning.resting
        assert abs(np.degrees(-leaning.pitch) - lean_deg) < 2.5, lean_deg
        pose = leaning.pose
        assert pose.shape == (6,)
        x_axis = pose_matrix(pose)[:3, 0]
        assert abs(np.degrees(np.arcsin(x_axis[2])) - lean_deg) < 2.5
        assert np.allclose(x_axis[:2] / np.linalg.norm(x_axis[:2]), [np.cos(0.4), np.sin(0.4)])
        cube = PerceivedObject("cube", cloud, centre, 0.4, np.array([0.05, 0.01, 0.03]))
        assert cube.pitch == 0.0 and cube.pose.shape == (4,)
    flat = peg(0.01)
    assert flat.pitch == 0.0 and flat.pose.shape == (4,)
    nearly, centre = leaning_top(4.0)
    assert PerceivedObject("peg", nearly, centre, 0.4, np.ones(3) * 0.01).pitch == 0.0
