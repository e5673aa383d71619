"""Partly hidden objects fitted with their known models, on synthetic top-camera frames.

The frames are ray-cast here (a table, one box-shaped object, and a flat occluder above one of
its ends, like a gripper), so the true pose is known without a simulator.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from svip.cell.objects import object_registry
from svip.perception import Frame, Label, load_perception_config, perceive
from svip.perception.models import CompletionParams, ObjectModel

OBJECTS = object_registry()
CONFIG = load_perception_config(objects=OBJECTS)
WIDTH, HEIGHT, FOCAL = 320, 240, 148.19  # the top camera at the learning resolution
CAMERA = np.array([0.0, 0.6, 0.8])  # 0.8 m above the table, looking down


def camera_pose() -> np.ndarray:
    T = np.diag([1.0, -1.0, -1.0, 1.0])
    T[:3, 3] = CAMERA
    return T


def intrinsics() -> np.ndarray:
    return np.array([[FOCAL, 0, (WIDTH - 1) / 2], [0, FOCAL, (HEIGHT - 1) / 2], [0, 0, 1.0]])


def ray_directions() -> np.ndarray:
    """(H*W, 3) world directions of the pixel rays (row-major), scaled to unit optical z."""
    K, T = intrinsics(), camera_pose()
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH]
    optical = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    return optical.reshape(-1, 3) @ T[:3, :3].T


def box_hit(dirs: np.ndarray, centre, yaw: float, half) -> np.ndarray:
    """Ray parameter t (optical depth) where each ray enters the box, inf where it misses."""
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    origin = (CAMERA - np.asarray(centre)) @ R
    d = dirs @ R
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-np.asarray(half) - origin) / d
        t2 = (np.asarray(half) - origin) / d
    near = np.nanmax(np.minimum(t1, t2), axis=1)
    far = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((near <= far) & (far > 0), near, np.inf)


def synthetic_frame(obj_half, obj_centre, obj_yaw, occluder=None) -> Frame:
    """A frame of the table, a peg-labelled box and an optional robot-labelled occluder box
    (centre, yaw, half-extents)."""
    dirs = ray_directions()
    t_table = CAMERA[2] / -dirs[:, 2]
    t_obj = box_hit(dirs, obj_centre, obj_yaw, obj_half)
    t_occ = np.full(len(dirs), np.inf) if occluder is None else box_hit(dirs, *occluder)
    t = np.stack([t_table, t_obj, t_occ], axis=1)
    which = np.argmin(t, axis=1)
    label_of = np.array([Label.TABLE, OBJECTS.label_of("peg"), Label.ROBOT], np.uint8)
    depth = t[np.arange(len(t)), which].astype(np.float32)  # t is the optical z (unit z rays)
    return Frame(
        depth.reshape(HEIGHT, WIDTH),
        label_of[which].reshape(HEIGHT, WIDTH),
        intrinsics(),
        camera_pose(),
    )


PEG_HALF = (0.06, 0.01, 0.01)


def without_models():
    """The perception settings with model fitting turned off."""
    return dataclasses.replace(
        CONFIG.cloud, completion=dataclasses.replace(CONFIG.cloud.completion, enabled=False)
    )


def centre_error(perception, truth) -> float:
    return float(np.linalg.norm(perception.object_centres["peg"][:2] - np.asarray(truth[:2])))


def yaw_error(perception, truth: float) -> float:
    d = (perception.object_yaw["peg"] - truth) % math.pi
    return min(d, math.pi - d)


# A flat occluder 8 cm above the table over the peg's +x end, its edge slanted across the peg
# (a gripper's outline): (centre, yaw, half-extents).
OCCLUDER = ((0.33, 0.45, 0.08), 0.5, (0.05, 0.04, 0.01))
CASES = [
    ((0.27, 0.45, 0.01), 0.0),
    ((0.26, 0.44, 0.01), 0.2),
    ((0.27, 0.46, 0.01), -0.15),
    ((0.27, 0.45, 0.04), 0.1),  # just lifted: the table is seen below it, past its bottom
]


@pytest.mark.parametrize(("centre", "yaw"), CASES)
def test_a_peg_half_under_an_occluder_gets_its_known_footprint(centre, yaw) -> None:
    frame = synthetic_frame(PEG_HALF, centre, yaw, OCCLUDER)
    seen = perceive(frame, CONFIG)
    # (the peg's side pixels within the table clearance count as table: its outline ring is a
    # little longer than its mask's, 0.095 of it hidden in the third case)
    assert seen.object_occlusion["peg"] > 0.08
    visible = perceive(frame, without_models())
    # the visible points alone: a short box, centred on the visible part
    assert visible.object_half_extents["peg"][0] < 0.05
    assert centre_error(visible, centre) > 0.01
    # the model's footprint where the frame agrees: much nearer the truth
    assert centre_error(seen, centre) < 0.004
    assert yaw_error(seen, yaw) < 0.03
    assert seen.object_half_extents["peg"][:2] == pytest.approx(PEG_HALF[:2])
    assert seen.object_centres["peg"][2] == pytest.approx(visible.object_centres["peg"][2])
    # the completed cloud spans the whole peg, and keeps every visible point
    cloud = seen.object_clouds["peg"]
    axis = np.array([math.cos(yaw), math.sin(yaw)])
    along = (cloud[:, :2] - np.asarray(centre[:2])) @ axis
    assert along.max() > 0.05 and along.min() < -0.05
    seen_points = visible.object_clouds["peg"]
    assert len(cloud) > len(seen_points)
    np.testing.assert_allclose(cloud[: len(seen_points)], seen_points)


def test_a_peg_in_full_view_is_measured_from_its_points_alone() -> None:
    frame = synthetic_frame(PEG_HALF, (0.2, 0.5, 0.01), 0.3)
    seen, visible = perceive(frame, CONFIG), perceive(frame, without_models())
    assert seen.object_occlusion["peg"] == 0.0
    np.testing.assert_array_equal(seen.object_centres["peg"], visible.object_centres["peg"])
    np.testing.assert_array_equal(seen.object_clouds["peg"], visible.object_clouds["peg"])
    assert centre_error(seen, (0.2, 0.5)) < 0.004


def test_an_object_unlike_its_model_keeps_its_visible_box() -> None:
    # twice as wide as the peg's model: no placement of the model agrees with the frame
    wide = (0.06, 0.02, 0.01)
    frame = synthetic_frame(wide, (0.27, 0.45, 0.01), 0.0, OCCLUDER)
    seen, visible = perceive(frame, CONFIG), perceive(frame, without_models())
    assert seen.object_occlusion["peg"] > 0.1
    np.testing.assert_array_equal(seen.object_centres["peg"], visible.object_centres["peg"])
    assert len(seen.object_clouds["peg"]) == len(visible.object_clouds["peg"])


def test_the_models_are_the_box_shapes_of_the_declared_objects() -> None:
    # objects.yaml's shapes; the pole is a cylinder (no box model), the bin is not graspable
    assert CONFIG.cloud.model_of("peg") == ObjectModel((0.06, 0.01, 0.01))
    assert CONFIG.cloud.model_of("socket") == ObjectModel((0.06, 0.022, 0.022))
    assert CONFIG.cloud.model_of("pole") is None
    assert CONFIG.cloud.model_of("bin") is None


@pytest.mark.parametrize(
    ("half_extents", "message"),
    [
        ((0.06, 0.01), "3 positive sizes"),
        ((0.01, 0.06, 0.01), "long"),
        ((0.06, 0.0, 0.01), "positive"),
    ],
)
def test_bad_object_models_are_rejected(half_extents, message) -> None:
    with pytest.raises(ValueError, match=message):
        ObjectModel(half_extents)


def test_bad_completion_settings_are_rejected() -> None:
    with pytest.raises(ValueError, match="unknown settings"):
        CompletionParams.from_mapping({"yaw_window": 0.4})
    with pytest.raises(ValueError, match="search_step_m"):
        CompletionParams.from_mapping({"search_step_m": 0})
    with pytest.raises(ValueError, match="max_disagreement"):
        CompletionParams.from_mapping({"max_disagreement": 1.5})


def boxes_frame(boxes) -> Frame:
    """A frame of the table and labelled boxes, each (object name, centre, yaw, half)."""
    dirs = ray_directions()
    hits = [CAMERA[2] / -dirs[:, 2]] + [box_hit(dirs, c, yaw, h) for _, c, yaw, h in boxes]
    t = np.stack(hits, axis=1)
    which = np.argmin(t, axis=1)
    label_of = np.array([Label.TABLE] + [OBJECTS.label_of(n) for n, *_ in boxes], np.uint8)
    depth = t[np.arange(len(t)), which].astype(np.float32)
    return Frame(
        depth.reshape(HEIGHT, WIDTH), label_of[which].reshape(HEIGHT, WIDTH), intrinsics(),
        camera_pose(),
    )  # fmt: skip


def bleed(frame: Frame, name: str, onto: str, px: int) -> Frame:
    """The frame with `name`'s mask dilated by px pixels over `onto`'s, as a segmenter errs."""
    from scipy.ndimage import binary_dilation

    labels = frame.labels.copy()
    grown = binary_dilation(labels == OBJECTS.label_of(name), iterations=px)
    labels[grown & (labels == OBJECTS.label_of(onto))] = OBJECTS.label_of(name)
    return dataclasses.replace(frame, labels=labels)


POLE = ("pole", (-0.03, 0.5, 0.15), 0.0, (0.0175, 0.0175, 0.15))  # 1.25 cm clear of the socket
SOCKET = ("socket", (-0.12, 0.5, 0.025), 0.0, (0.06, 0.022, 0.025))


def test_a_pole_bled_onto_the_socket_beside_it_keeps_its_footprint() -> None:
    frame = bleed(boxes_frame([POLE, SOCKET]), "pole", "socket", 3)
    off = dataclasses.replace(CONFIG, cloud=dataclasses.replace(CONFIG.cloud, overflow_m=0.0))
    spread, seen = perceive(frame, off), perceive(frame, CONFIG)
    # the bled mask takes points on the socket's top: the pole's box reaches over the socket
    assert spread.object_half_extents["pole"][0] > 0.0175 + 0.01
    # trimmed, the pole is its own footprint where it stands, and keeps its height
    assert np.all(seen.object_half_extents["pole"][:2] <= 0.0175 + 0.004)
    assert np.linalg.norm(seen.object_centres["pole"][:2] - (-0.03, 0.5)) < 0.004
    assert seen.object_half_extents["pole"][2] == pytest.approx(0.15, abs=0.01)
    # none of the socket's top is left in its cloud
    beyond = np.abs(seen.object_clouds["pole"][:, :2] - (-0.03, 0.5)) > 0.0175 + 0.004
    assert not beyond.any()
    # the socket, which the bleed only took from, is measured as before
    np.testing.assert_array_equal(seen.object_centres["socket"], spread.object_centres["socket"])


def test_an_object_wider_than_declared_at_its_own_height_is_not_cut_down() -> None:
    wide = ("peg", (0.2, 0.5, 0.01), 0.3, (0.06, 0.03, 0.01))  # three times the peg's width
    frame = boxes_frame([wide])
    off = dataclasses.replace(CONFIG, cloud=dataclasses.replace(CONFIG.cloud, overflow_m=0.0))
    seen, plain = perceive(frame, CONFIG), perceive(frame, off)
    assert seen.object_half_extents["peg"][1] > 0.025
    np.testing.assert_array_equal(seen.object_clouds["peg"], plain.object_clouds["peg"])


def test_a_fragment_topped_below_its_model_is_not_completed_to_a_whole_object() -> None:
    # A socket lifted in the fingers: its mask bled onto the table behind it leaves a fragment
    # 1.5 cm high beside a gripper (xy-ood 730015). Completed at that height, the fragment was
    # a whole socket lying on the table (545 points), and the held account dropped the grasp.
    fragment = ("socket", (0.2, 0.5, 0.0075), 0.0, (0.025, 0.012, 0.0075))
    frame = boxes_frame([fragment])
    gripper = box_hit(ray_directions(), (0.21, 0.5, 0.1), 0.0, (0.02, 0.03, 0.01))
    depth, labels = frame.depth.reshape(-1).copy(), frame.labels.reshape(-1).copy()
    nearer = gripper < depth
    depth[nearer], labels[nearer] = gripper[nearer], Label.ROBOT
    frame = dataclasses.replace(
        frame, depth=depth.reshape(HEIGHT, WIDTH), labels=labels.reshape(HEIGHT, WIDTH)
    )
    seen, visible = perceive(frame, CONFIG), perceive(frame, without_models())
    assert seen.object_occlusion["socket"] > 0.1  # the gripper hides part of its outline
    # the fragment's own box and points, not the socket's footprint
    np.testing.assert_array_equal(seen.object_centres["socket"], visible.object_centres["socket"])
    assert seen.object_half_extents["socket"][0] < 0.03
    assert len(seen.object_clouds["socket"]) == len(visible.object_clouds["socket"])
    # with the rule off (any drop allowed), the fragment is completed to the model
    lax = dataclasses.replace(
        CONFIG.cloud,
        completion=dataclasses.replace(CONFIG.cloud.completion, max_top_drop_m=1.0),
    )
    made_up = perceive(frame, lax)
    assert made_up.object_half_extents["socket"][0] == pytest.approx(0.06)
    assert len(made_up.object_clouds["socket"]) > 2 * len(visible.object_clouds["socket"])
