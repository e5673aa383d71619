"""Perception from the top camera of the simulated cell (svip.cell.InsertionCell).

The true object poses are read from the simulator here only, as ground truth for the checks.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from svip.cell import InsertionCell, ObjectPose, Setup
from svip.cell.objects import object_registry
from svip.perception import (
    DepthCamera,
    Frame,
    Label,
    LabelPatterns,
    NoiseParams,
    add_depth_noise,
    backproject,
    camera_pose,
    geom_label_table,
    intrinsics,
    load_perception_config,
    noisy_frame,
    perceive,
)
from svip.perception.camera import MUJOCO_CAM_TO_OPTICAL

OBJECTS = object_registry()
CONFIG = load_perception_config(objects=OBJECTS)
TOP_HEIGHT = 0.8  # the MJCF's top camera is 0.8 m above the table top (z = 0)


class Scene:
    """The cell at its start pose with objects placed where a test wants them."""

    def __init__(self) -> None:
        self.cell = InsertionCell()
        self.reset()

    @property
    def model(self) -> mujoco.MjModel:
        return self.cell.model

    @property
    def data(self) -> mujoco.MjData:
        return self.cell.data

    def reset(
        self,
        peg: tuple[float, float, float] = (0.15, 0.5, 0.0),
        socket: tuple[float, float, float] = (-0.15, 0.5, 0.0),
        pole: tuple[float, float, float] | None = None,
    ) -> None:
        poses = {"peg": ObjectPose(*peg), "socket": ObjectPose(*socket)}
        if pole is not None:
            poses["pole"] = ObjectPose(*pole)
        self.cell.reset_to(Setup("unsafe" if pole else "id", 0, poses))

    def settle(self, steps: int = 10) -> None:
        """Hold the start pose for a few control steps (physics lets the objects settle)."""
        for _ in range(steps):
            self.cell.step(self.cell.start_command)

    def hide_under_table(self, name: str) -> None:
        joint = {"peg": "red_peg_joint", "socket": "blue_socket_joint"}[name]
        adr = self.model.jnt_qposadr[self.model.joint(joint).id]
        self.data.qpos[adr + 2] = -0.2
        mujoco.mj_forward(self.model, self.data)

    def true_position(self, name: str) -> np.ndarray:
        return self.cell.object_state(name).position

    def true_yaw(self, name: str) -> float:
        w, x, y, z = self.cell.object_state(name).quaternion
        return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def yaw_difference(a: float, b: float) -> float:
    """Difference of two axis directions (modulo pi), in [0, pi/2]."""
    d = (a - b) % math.pi
    return min(d, math.pi - d)


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene()


@pytest.fixture(scope="module")
def camera(scene: Scene):
    with DepthCamera(scene.model, CONFIG.camera, CONFIG.labels) as cam:
        yield cam


def test_label_table_maps_the_scene_geoms(scene: Scene) -> None:
    table = geom_label_table(scene.model, CONFIG.labels)

    def label(geom: str) -> int:
        return int(table[scene.model.geom(geom).id])

    assert label("red_peg") == OBJECTS.label_of("peg") == 5  # bags recorded with 5 stay valid
    assert label("pin") == OBJECTS.label_of("socket") == 6
    assert all(label(f"socket-{i}") == OBJECTS.label_of("socket") for i in range(1, 5))
    assert label("table") == Label.TABLE
    for side in ("left", "right"):
        for finger in ("left", "right"):
            geom = f"vx300s_{side}/10_{finger}_gripper_finger"
            assert label(geom) == Label[f"GRIPPER_{side.upper()}"]
        assert label(f"vx300s_{side}/3_upper_arm") == Label.ROBOT
        assert label(f"vx300s_{side}/7_gripper") == Label.ROBOT


def test_unknown_label_in_config_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown label 'cup'"):
        LabelPatterns.from_mapping({"cup": {"geoms": ["cup*"]}}, OBJECTS)


def test_camera_pose_follows_the_optical_convention(scene: Scene) -> None:
    T = camera_pose(scene.model, scene.data, "top")
    # The top camera looks straight down with image rows running towards -y.
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-9)
    np.testing.assert_allclose(T[:3, 0], [1, 0, 0], atol=1e-9)
    np.testing.assert_allclose(T[:3, 1], [0, -1, 0], atol=1e-9)
    np.testing.assert_allclose(T[:3, 3], [0.0, 0.6, TOP_HEIGHT], atol=1e-9)
    np.testing.assert_allclose(MUJOCO_CAM_TO_OPTICAL @ MUJOCO_CAM_TO_OPTICAL, np.eye(3))


def test_depth_is_linear_z_depth_in_metres(scene: Scene, camera: DepthCamera) -> None:
    scene.reset()
    frame = camera.capture(scene.data)
    table = frame.labels == Label.TABLE
    assert table.sum() > 1000
    # z-depth, not ray length: every table pixel, even near the image border, is 0.8 m away.
    np.testing.assert_allclose(frame.depth[table], TOP_HEIGHT, atol=2e-4)
    # Where nothing was drawn (beyond the table) depth is missing (0), not the far plane.
    background = frame.labels == Label.BACKGROUND
    assert background.any() and np.all(frame.depth[background] == 0)


def test_table_cloud_spans_the_table(scene: Scene, camera: DepthCamera) -> None:
    scene.reset()
    frame = camera.capture(scene.data)
    points, mask = backproject(frame.depth, frame.K, frame.T_world_cam)
    table = points[frame.labels[mask] == Label.TABLE]
    np.testing.assert_allclose(table[:, 2], 0.0, atol=2e-4)
    # The table top spans y = 0.6 +- 0.381 (its edges along x are seen unoccluded).
    pixel = TOP_HEIGHT / frame.K[1, 1]
    assert abs(table[:, 1].min() - (0.6 - 0.381)) < 1.5 * pixel
    assert abs(table[:, 1].max() - (0.6 + 0.381)) < 1.5 * pixel


PLACEMENTS = [  # (peg x, y, yaw), (socket x, y, yaw): clear of the grippers' shadows
    ((0.15, 0.50, 0.0), (-0.15, 0.50, 0.0)),
    ((0.10, 0.42, 0.7), (-0.12, 0.58, -1.1)),
    ((0.14, 0.60, -0.4), (-0.08, 0.45, 1.3)),
    ((0.06, 0.55, 1.5), (-0.18, 0.40, 0.3)),
]


@pytest.mark.parametrize(("peg", "socket"), PLACEMENTS)
def test_object_centres_match_the_true_poses(scene, camera, peg, socket) -> None:
    scene.reset(peg, socket)
    scene.settle()
    perception = perceive(camera.capture(scene.data), CONFIG)
    for name, half_extents in (("peg", (0.06, 0.01, 0.01)), ("socket", (0.06, 0.02, 0.022))):
        truth = scene.true_position(name)
        centre = perception.object_centres[name]
        assert centre is not None, name
        assert np.linalg.norm(centre - truth) < 0.01, (name, centre, truth)
        cloud = perception.object_clouds[name]
        assert len(cloud) >= CONFIG.cloud.min_points
        assert yaw_difference(perception.object_yaw[name], scene.true_yaw(name)) < 0.06
        np.testing.assert_allclose(perception.object_half_extents[name], half_extents, atol=0.008)
        assert perception.object_occlusion[name] == 0.0
    assert perception.object_centres["pole"] is None
    assert len(perception.object_clouds["pole"]) == 0


def test_gripper_centres_lie_on_the_fingers(scene: Scene, camera: DepthCamera) -> None:
    scene.reset()
    perception = perceive(camera.capture(scene.data), CONFIG)
    for arm in ("left", "right"):
        ids = [
            scene.model.geom(f"vx300s_{arm}/10_{f}_gripper_finger").id for f in ("left", "right")
        ]
        fingers = scene.data.geom_xpos[ids].mean(axis=0)
        centre = perception.gripper_centres[arm]
        assert centre is not None
        # Seen from above: the finger tops, so the centre is a little above the fingers' middle.
        assert np.linalg.norm(centre[:2] - fingers[:2]) < 0.012
        assert 0.0 < centre[2] - fingers[2] < 0.03


def test_scene_cloud_carries_labels(scene: Scene, camera: DepthCamera) -> None:
    scene.reset()
    perception = perceive(camera.capture(scene.data), CONFIG)
    assert perception.scene_cloud.shape == (len(perception.labels), 3)
    present = set(np.unique(perception.labels).tolist())
    peg = OBJECTS.label_of("peg")
    assert {Label.TABLE, Label.ROBOT, peg, OBJECTS.label_of("socket")} <= present
    assert Label.BACKGROUND not in present
    peg_points = perception.scene_cloud[perception.labels == peg]
    np.testing.assert_allclose(peg_points, perception.object_clouds["peg"])


def test_hidden_object_has_an_empty_cloud_and_no_centre(scene, camera) -> None:
    scene.reset()
    scene.hide_under_table("peg")  # the camera cannot see through the table top
    perception = perceive(camera.capture(scene.data), CONFIG)
    assert perception.object_clouds["peg"].shape == (0, 3)
    assert perception.object_centres["peg"] is None
    assert perception.object_yaw["peg"] is None
    assert perception.object_half_extents["peg"] is None
    assert perception.object_centres["socket"] is not None


def test_an_object_under_a_gripper_is_reported_as_partly_hidden(scene, camera) -> None:
    scene.reset(socket=(-0.30, 0.44, -0.25))  # half under the left gripper
    frame = camera.capture(scene.data)
    perception = perceive(frame, CONFIG)
    assert perception.object_centres["socket"] is not None
    assert perception.object_occlusion["socket"] > 0.2
    assert perception.object_occlusion["peg"] == 0.0
    # Without the object's model only the visible half is measured: short and off centre.
    no_model = dataclasses.replace(
        CONFIG.cloud, completion=dataclasses.replace(CONFIG.cloud.completion, enabled=False)
    )
    visible = perceive(frame, no_model)
    truth = scene.true_position("socket")
    assert visible.object_half_extents["socket"][0] < 0.045
    assert np.linalg.norm(visible.object_centres["socket"][:2] - truth[:2]) > 0.015
    # With it, the known footprint is placed under the gripper where the frame allows.
    centre = perception.object_centres["socket"]
    assert np.linalg.norm(centre[:2] - truth[:2]) < 0.005
    assert yaw_difference(perception.object_yaw["socket"], -0.25) < 0.03
    assert perception.object_half_extents["socket"][:2] == pytest.approx([0.06, 0.022])
    # The cloud gets the hidden part of the top face (the grasp frame is fitted to it).
    cloud = perception.object_clouds["socket"]
    assert len(cloud) > len(visible.object_clouds["socket"])
    along = (cloud[:, :2] - truth[:2]) @ [math.cos(-0.25), math.sin(-0.25)]
    assert along.min() < -0.05 and along.max() > 0.05


def test_a_standing_pole_is_found() -> None:
    pole_scene = Scene()
    pole_scene.reset(peg=(0.15, 0.55, 0.0), socket=(-0.15, 0.45, 0.0), pole=(0.02, 0.45, 0.0))
    pole_scene.settle()
    with DepthCamera(pole_scene.model, CONFIG.camera, CONFIG.labels) as cam:
        perception = perceive(cam.capture(pole_scene.data), CONFIG)
    centre = perception.object_centres["pole"]
    assert centre is not None
    # Only its top is seen; nothing holds it, so it stands on the table.
    np.testing.assert_allclose(centre, pole_scene.true_position("pole"), atol=0.01)
    assert perception.object_half_extents["pole"][2] == pytest.approx(0.15, abs=0.01)


def test_backprojection_of_a_synthetic_depth_image() -> None:
    rng = np.random.default_rng(7)
    height, width = 24, 32
    K = np.array([[40.0, 0.0, 15.5], [0.0, 40.0, 11.5], [0.0, 0.0, 1.0]])
    # A camera at (0.3, -0.2, 1.5) turned about an arbitrary axis.
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = 0.8
    A = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + math.sin(angle) * A + (1 - math.cos(angle)) * A @ A
    T[:3, 3] = [0.3, -0.2, 1.5]
    # World points made from known camera-frame points at pixel centres.
    pixels = [(3, 5, 1.2), (0, 0, 0.5), (23, 31, 2.0), (11, 16, 0.9)]  # (row, col, depth)
    depth = np.zeros((height, width), np.float32)
    expected = []
    for v, u, z in pixels:
        depth[v, u] = z
        cam_point = np.array([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z])
        expected.append(T[:3, :3] @ cam_point + T[:3, 3])
    points, mask = backproject(depth, K, T)
    assert mask.sum() == len(pixels)
    order = np.argsort([v * width + u for v, u, _ in pixels])  # row-major
    np.testing.assert_allclose(points, np.array(expected)[order], atol=1e-5)
    # Projecting the points back gives the pixels and depths.
    cam = (points - T[:3, 3]) @ T[:3, :3]
    uv = cam @ K.T
    np.testing.assert_allclose(
        uv[:, :2] / uv[:, 2:], [[u, v] for v, u, _ in sorted(pixels)], atol=1e-4
    )


def test_noise_is_seeded_and_changes_depth(scene: Scene, camera: DepthCamera) -> None:
    scene.reset()
    clean = camera.capture(scene.data)
    params = dataclasses.replace(CONFIG.noise, enabled=True)
    a = add_depth_noise(clean.depth, params, 3)
    b = add_depth_noise(clean.depth, params, 3)
    c = add_depth_noise(clean.depth, params, 4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    valid = clean.depth > 0
    kept = valid & (a > 0)
    dropped = valid & (a == 0)
    assert 0.005 < dropped.sum() / valid.sum() < 0.2
    table = kept & (clean.labels == Label.TABLE)
    error = a[table] - clean.depth[table]
    sigma = params.sigma_base_m + params.sigma_quadratic_per_m * TOP_HEIGHT**2
    assert 0.7 * sigma < error.std() < 1.5 * sigma
    assert abs(error.mean()) < 0.2 * sigma
    # The peg's borders (depth steps) lose pixels far more often than the open table does.
    peg = clean.labels == OBJECTS.label_of("peg")
    inner = peg.copy()
    for axis in (0, 1):
        for shift in (1, -1):
            inner &= np.roll(peg, shift, axis=axis)
    border = peg & ~inner
    assert (a[border] == 0).mean() > 0.3
    assert (a[valid & (clean.labels == Label.TABLE)] == 0).mean() < 0.05
    # Perception still finds the objects in a noisy frame.
    perception = perceive(noisy_frame(clean, params, 5), CONFIG)
    assert perception.object_centres["peg"] is not None


def test_noise_parameters_are_checked() -> None:
    with pytest.raises(ValueError, match="dropout_prob"):
        NoiseParams(dropout_prob=1.5)
    with pytest.raises(ValueError, match="unknown keys"):
        NoiseParams.from_mapping({"sigma": 0.1})


def good_arrays(height: int = 4, width: int = 5) -> dict[str, np.ndarray]:
    return {
        "depth": np.full((height, width), 1.0, np.float32),
        "labels": np.zeros((height, width), np.uint8),
        "K": np.array([[10.0, 0, 2.0], [0, 10.0, 1.5], [0, 0, 1]]),
        "T_world_cam": np.eye(4),
    }


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"depth": np.zeros((0, 0), np.float32)}, "non-empty"),
        ({"depth": np.ones(5, np.float32)}, "non-empty"),
        ({"depth": np.full((4, 5), np.nan, np.float32)}, "NaN"),
        ({"depth": -np.ones((4, 5), np.float32)}, "negative"),
        ({"depth": np.ones((4, 5), np.int32)}, "float"),
        ({"labels": np.zeros((4, 6), np.uint8)}, "labels"),
        ({"K": np.eye(4)}, "K"),
        ({"T_world_cam": np.eye(3)}, "T_world_cam"),
        ({"T_world_cam": np.diag([1.0, 1.0, -1.0, 1.0])}, "rotation"),
    ],
)
def test_bad_frames_are_rejected(change: dict, message: str) -> None:
    arrays = good_arrays() | change
    with pytest.raises(ValueError, match=message):
        Frame(**arrays)


def test_bad_input_to_perception_is_rejected() -> None:
    arrays = good_arrays()
    with pytest.raises(ValueError, match="no valid pixel"):
        perceive(Frame(**(arrays | {"depth": np.zeros((4, 5), np.float32)})), CONFIG)
    with pytest.raises(ValueError, match="NaN"):
        backproject(np.full((4, 5), np.nan), arrays["K"], arrays["T_world_cam"])
    with pytest.raises(ValueError, match="non-empty"):
        backproject(np.ones((2, 3, 4)), arrays["K"], arrays["T_world_cam"])
    with pytest.raises(ValueError, match="PerceptionConfig or CloudParams"):
        perceive(Frame(**arrays), {"voxel_size_m": 0.01})
    with pytest.raises(ValueError, match="NaN"):
        add_depth_noise(np.full((4, 5), np.nan, np.float32), CONFIG.noise)


def test_unknown_camera_is_rejected(scene: Scene) -> None:
    with pytest.raises(ValueError, match=r"unknown camera 'roof'.*top"):
        intrinsics(scene.model, "roof", 320, 240)
