"""The cloud filters of svip.perception.clouds keep what open3d's filters keep, on rendered
frames and on random clouds; the label grouping is the per-label selection; a camera with a
still tolerance renders a still scene once and a moved one again."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import open3d as o3d
import pytest

from svip.cell.env import InsertionCell
from svip.perception.camera import DepthCamera
from svip.perception.clouds import (
    CloudParams,
    backproject,
    filter_cloud,
    label_clouds,
    perceive,
)
from svip.perception.settings import load_perception_config


def open3d_filter(points: np.ndarray, params: CloudParams, label: int | None) -> np.ndarray:
    """The filter as open3d's own calls make it (the reference)."""
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    voxel = params.voxel_size_of(label)
    if voxel > 0:
        cloud = cloud.voxel_down_sample(voxel)
    if params.stat_nb_neighbors > 0 and len(cloud.points) > params.stat_nb_neighbors:
        cloud, _ = cloud.remove_statistical_outlier(params.stat_nb_neighbors, params.stat_std_ratio)
    if params.radius_nb_points > 0 and len(cloud.points) > 0:
        cloud, _ = cloud.remove_radius_outlier(params.radius_nb_points, params.radius_m)
    return np.asarray(cloud.points).reshape(-1, 3)


@pytest.fixture(scope="module")
def frames():
    """Frames of two scenes at 640x480, as the camera delivers them ideal and realistic."""
    config = load_perception_config()
    out = []
    for setup, seed in (("xyh-ood", 1), ("unsafe", 2)):
        cell = InsertionCell()
        cell.reset(setup, seed)
        with DepthCamera(cell.model, config.camera_at(640, 480), config.labels) as camera:
            true = camera.capture(cell.data)
        for profile in ("ideal", "realistic"):
            trial = config.trial_camera(config.profile(profile), seed, [5, 6, 7])
            out.append(trial.deliver(true))
    return config, out


def test_each_label_cloud_is_what_open3d_keeps(frames) -> None:
    config, delivered = frames
    params = config.cloud
    compared = 0
    for frame in delivered:
        points, mask = backproject(frame.depth, frame.K, frame.T_world_cam)
        labels = frame.labels[mask]
        for label in np.unique(labels).tolist():
            if label == 0:
                continue
            selected = points[labels == label]
            ours = filter_cloud(selected, params, label)
            assert np.array_equal(ours, open3d_filter(selected, params, label)), label
            compared += len(ours) > params.stat_nb_neighbors
    assert compared >= 8  # table, robot, grippers and objects of four frames were filtered


def test_random_clouds_keep_what_open3d_keeps() -> None:
    rng = np.random.default_rng(3)
    for trial in range(150):
        n = int(rng.integers(5, 3000))
        points = rng.normal(size=(n, 3)) * rng.uniform(0.003, 0.05)
        points[: n // 20] += rng.normal(size=(n // 20, 3)) * 0.1  # outliers
        params = CloudParams(
            voxel_size_m=float(rng.choice([0.0, 0.004])),
            voxel_size_by_label=(),
            stat_nb_neighbors=int(rng.integers(0, 20)),
            stat_std_ratio=float(rng.uniform(0.5, 3.0)),
            radius_nb_points=int(rng.integers(0, 8)),
            radius_m=float(rng.uniform(0.002, 0.03)),
        )
        ours = filter_cloud(points, params)
        assert np.array_equal(ours, open3d_filter(points, params, None)), (trial, params)
        if trial < 10:  # the filters remove something: the comparison is not of unfiltered clouds
            assert len(ours) < n


def test_label_clouds_are_the_per_label_selections_filtered(frames) -> None:
    config, delivered = frames
    frame = delivered[1]
    points, mask = backproject(frame.depth, frame.K, frame.T_world_cam)
    labels = frame.labels[mask]
    wanted = {1, 2, 3, 4, 5, 6, 7, 30}  # 30: a label no pixel has
    clouds = label_clouds(points, labels, wanted, config.cloud)
    assert set(clouds) == wanted and clouds[30].shape == (0, 3)
    for label in wanted:
        expected = filter_cloud(points[labels == label], config.cloud, label)
        assert np.array_equal(clouds[label], expected), label


def test_a_still_scene_is_rendered_once_and_a_moved_one_again() -> None:
    config = load_perception_config()
    cell = InsertionCell()
    cell.reset("id", 0)
    still = dataclasses.replace(config.camera, still_tolerance_m=1e-7)
    with (
        DepthCamera(cell.model, still, config.labels) as camera,
        DepthCamera(cell.model, config.camera, config.labels) as plain,
    ):
        first = camera.capture(cell.data)
        again = camera.capture(cell.data, stamp=5.0)
        assert camera.renders == 1
        assert again.stamp == 5.0
        assert np.array_equal(again.depth, first.depth)
        assert np.array_equal(again.labels, first.labels)
        again.depth[:] = 0  # a frame's arrays are its own: the kept render is untouched
        assert np.array_equal(camera.capture(cell.data).depth, first.depth)
        cell.data.qpos[0] += 0.3  # the left arm's waist turns: the scene changes
        mujoco.mj_forward(cell.model, cell.data)
        moved = camera.capture(cell.data)
        assert camera.renders == 2
        reference = plain.capture(cell.data)
        assert np.array_equal(moved.depth, reference.depth)
        assert np.array_equal(moved.labels, reference.labels)
        assert not np.array_equal(moved.labels, first.labels)
        plain.capture(cell.data)
        assert plain.renders == 2  # no tolerance (the default): every capture renders


def test_pixel_rays_are_those_of_each_frame(frames) -> None:
    """The pixel offsets kept per camera are those of the frame's own size and K."""
    config, delivered = frames
    frame = delivered[0]
    K = frame.K.copy()
    K[0, 0] /= 2
    K[1, 1] /= 2
    K[:2, 2] = [(320 - 1) / 2, (240 - 1) / 2]
    small = dataclasses.replace(
        frame,
        depth=np.ascontiguousarray(frame.depth[::2, ::2]),
        labels=np.ascontiguousarray(frame.labels[::2, ::2]),
        K=K,
    )
    for f in (frame, small, frame):
        points, mask = backproject(f.depth, f.K, f.T_world_cam)
        v, u = np.nonzero(mask)
        z = f.depth[mask].astype(np.float64)
        x = (u - f.K[0, 2]) * z / f.K[0, 0]
        y = (v - f.K[1, 2]) * z / f.K[1, 1]
        T = f.T_world_cam
        assert np.array_equal(points, np.column_stack([x, y, z]) @ T[:3, :3].T + T[:3, 3])
    assert len(perceive(small, config).scene_cloud) < len(perceive(frame, config).scene_cloud)
