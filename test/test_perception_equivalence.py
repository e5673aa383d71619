"""Perception's faster parts compute what the slower forms did, on frames rendered mid-task
(arms over the objects, so the footprint fit runs) and on random inputs: the model fit is the
former exhaustive search (every free sample at every yaw, placements counted as the product of
the per-axis hits), given the former cut of the frame's points; the scene cloud's table and
arms are voxelled only, while every object's and gripper's cloud, box and centre is as with
every label filtered."""

from __future__ import annotations

import dataclasses

import numpy as np
import open3d as o3d
import pytest
from scipy.ndimage import find_objects

import svip.perception.clouds as clouds
import svip.perception.models as models
import svip.perception.occlusion as occlusion
from svip.cell import SETUP_NAMES
from svip.cell.env import InsertionCell
from svip.demos.scripts import task_script
from svip.perception.camera import DepthCamera
from svip.perception.clouds import perceive
from svip.perception.labels import Label
from svip.perception.settings import load_perception_config

CONFIG = load_perception_config()


@pytest.fixture(scope="module")
def frames():
    """640x480 frames of the scripted insertion while the grippers reach down over the objects
    and close on them (steps 60, 110, 160 of setup id seed 0), ideal and realistic."""
    cell = InsertionCell()
    placement = cell.reset("id", 0)
    actions = task_script(cell.task).actions(placement, cell.start_command)
    trial = CONFIG.trial_camera(CONFIG.profile("realistic"), 0)
    out = []
    with DepthCamera(cell.model, CONFIG.camera_at(640, 480), CONFIG.labels) as camera:
        for step, action in enumerate(actions[:160], start=1):
            cell.step(action)
            if step in (60, 110, 160):
                true = camera.capture(cell.data)
                out += [true, trial.deliver(true)]
    return out


def hits(coords: np.ndarray, starts: np.ndarray, length: float, grow: float) -> np.ndarray:
    """(len(starts), N) float32: 1 where coords lie in [start - grow, start + length + grow]."""
    c, s = coords[None, :], starts[:, None]
    return ((c >= s - grow) & (c <= s + length + grow)).astype(np.float32)


def hits_product(along: tuple, across: tuple, shape: tuple[int, int]) -> np.ndarray:
    """The placement counts as the (na, N) @ (N, nb) product of the hits (the former count)."""
    return hits(*along) @ hits(*across).T


def assert_counts_are_the_hits_product(along: tuple, across: tuple) -> None:
    shape = (len(along[1]), len(across[1]))
    counts = models._counts(models._spans(*along), models._spans(*across), shape)
    expected = hits_product(along, across, shape)
    assert counts.dtype == expected.dtype
    np.testing.assert_array_equal(counts, expected)


def exhaustive_search(yaws, inside_xy, free_xy, size, params) -> list:
    """Every placement counted at every yaw (the former search)."""
    out = []
    for yaw in yaws:
        p = models._placements(float(yaw), inside_xy, size, params)
        if p is None:
            out.append((np.full((1, 1), np.inf), np.empty(0), np.empty(0)))
        else:
            out.append((p.outside + models._blocked(p, free_xy, size, params), p.a, p.b))
    return out


def test_model_fits_of_rendered_frames_are_the_former_searchs(frames, monkeypatch) -> None:
    """Every footprint fit of the frames, as fitted and with every free sample counted at
    every yaw by the hits product: the same centre, yaw and disagreement."""
    fits = []
    fit = clouds.fit_model_footprint
    monkeypatch.setattr(clouds, "fit_model_footprint", lambda *a: fits.append(a) or fit(*a))
    for frame in frames:
        perceive(frame, CONFIG)
    assert len(fits) >= 8  # the fit ran on both objects of most frames
    ours = [fit(*a) for a in fits]
    monkeypatch.setattr(models, "_within_reach", lambda free_xy, *_: free_xy)
    monkeypatch.setattr(models, "_search", exhaustive_search)
    monkeypatch.setattr(models, "_spans", lambda *axis: axis)
    monkeypatch.setattr(models, "_counts", hits_product)
    for args, footprint in zip(fits, ours, strict=True):
        former = fit(*args)
        assert (footprint is None) == (former is None)
        if footprint is not None:
            np.testing.assert_array_equal(footprint.centre_xy, former.centre_xy)
            assert (footprint.yaw, footprint.disagreement) == (former.yaw, former.disagreement)


def test_the_free_points_of_rendered_frames_are_the_former_cut(frames, monkeypatch) -> None:
    """The free points the fit is given are those of every frame point within reach of the
    box's centre in xy, lower than the object's top by the margin and not of its label."""
    given, fits = [], []
    measure, fit = clouds.measure_hidden_object, clouds.fit_model_footprint

    def measured(key, cloud, box, pixels, resting, params):
        given.append((key, box, pixels, params))
        return measure(key, cloud, box, pixels, resting, params)

    monkeypatch.setattr(clouds, "measure_hidden_object", measured)
    monkeypatch.setattr(
        clouds, "fit_model_footprint", lambda *a: fits.append((given[-1], a)) or fit(*a)
    )
    for frame in frames:
        perceive(frame, CONFIG)
    assert len(fits) >= 8
    for (key, box, pixels, params), args in fits:
        top_z, model = args[3], args[4]
        reach = model.footprint[0] + 0.02
        near = np.linalg.norm(pixels.points[:, :2] - box.centre[:2], axis=1) < reach
        free = near & (pixels.points[:, 2] < top_z - params.completion.free_margin_m)
        free &= pixels.labels != params.label_of(key)
        np.testing.assert_array_equal(args[1], pixels.points[free])


def test_placement_counts_of_random_coordinates_are_the_hits_product() -> None:
    rng = np.random.default_rng(5)
    for _ in range(200):
        axes = []
        for _ in range(2):
            step = float(rng.choice([0.001, 0.0007]))
            starts = np.arange(rng.uniform(-0.3, 0.3), rng.uniform(0.3, 0.4), step)
            starts = starts[: int(rng.integers(0, 60))]
            length, grow = float(rng.uniform(0.0, 0.15)), float(rng.choice([0.002, -0.001, 0.0]))
            coords = rng.uniform(-0.4, 0.6, int(rng.integers(0, 300)))
            if len(starts):  # coordinates on the interval bounds themselves
                on = rng.integers(0, len(starts), len(coords) // 3)
                coords[: len(on)] = np.where(
                    rng.random(len(on)) < 0.5, starts[on] - grow, starts[on] + length + grow
                )
            axes.append((coords, starts, length, grow))
        n = min(len(axes[0][0]), len(axes[1][0]))
        along, across = ((a[0][:n], *a[1:]) for a in axes)
        assert_counts_are_the_hits_product(along, across)


def test_the_table_and_arms_are_voxelled_only_and_the_rest_is_filtered_as_before(frames) -> None:
    assert set(CONFIG.cloud.unfiltered_labels) == {Label.TABLE, Label.ROBOT}
    every = dataclasses.replace(CONFIG.cloud, unfiltered_labels=())
    added = []
    for frame in frames:
        seen, filtered = perceive(frame, CONFIG), perceive(frame, every)
        assert seen.table_height == filtered.table_height
        for part in ("object_centres", "object_yaw", "object_half_extents", "object_occlusion"):
            assert getattr(seen, part).keys() == getattr(filtered, part).keys()
            for key, value in getattr(seen, part).items():
                np.testing.assert_array_equal(value, getattr(filtered, part)[key])
        for part in ("object_clouds", "gripper_clouds", "gripper_centres"):
            for key, value in getattr(seen, part).items():
                np.testing.assert_array_equal(value, getattr(filtered, part)[key])
        for label in np.unique(np.concatenate([seen.labels, filtered.labels])).tolist():
            ours = seen.scene_cloud[seen.labels == label]
            theirs = filtered.scene_cloud[filtered.labels == label]
            if label not in (Label.TABLE, Label.ROBOT):
                np.testing.assert_array_equal(ours, theirs)
                continue
            # the voxels the outlier filters would keep are all there, and a few more
            assert {tuple(p) for p in theirs} <= {tuple(p) for p in ours}
            added.append((len(ours) - len(theirs)) / len(theirs))
    assert 0 < np.mean(added) < 0.05


# The frame's faster forms (a take of rows for a boolean cut, a column at a time for a
# broadcast, each object's occlusion in its mask's window, the cell parts' voxel grid in
# numpy): perceive gives what the former forms gave, bit for bit, on frames of every setup.


def former_world_points(depth, K, T_world_cam):
    """The former backprojection: the boolean cuts and one broadcast add."""
    depth = np.asarray(depth)
    mask = depth > 0
    K = np.asarray(K, dtype=float)
    du, dv = clouds._pixel_offsets(depth.shape, K)
    z = depth[mask].astype(np.float64)
    points = np.column_stack([du[mask] * z / K[0, 0], dv[mask] * z / K[1, 1], z])
    T = np.asarray(T_world_cam, dtype=float)
    world = points @ T[:3, :3].T
    world += T[:3, 3]
    return world, mask


def open3d_voxels(points, voxel, max_cells_per_point=4):
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    return np.asarray(cloud.voxel_down_sample(voxel).points).reshape(-1, 3)


def in_order(points: np.ndarray) -> np.ndarray:
    """The rows sorted (x, then y, then z): a cloud as a set of points."""
    return points[np.lexsort(points.T[::-1])]


@pytest.fixture(scope="module")
def setup_frames(frames):
    """Reset frames of every setup (seeds 0, 1) at 640x480 and 320x240, ideal and realistic,
    and the mid-task frames above."""
    out = list(frames)
    trial = CONFIG.trial_camera(CONFIG.profile("realistic"), 0)
    for setup in SETUP_NAMES:
        for seed in (0, 1):
            cell = InsertionCell()
            cell.reset(setup, seed)
            for size in ((640, 480), (320, 240)):
                with DepthCamera(cell.model, CONFIG.camera_at(*size), CONFIG.labels) as camera:
                    true = camera.capture(cell.data)
                out += [true, trial.deliver(true)]
    return out


def test_perceive_gives_what_the_former_forms_gave(setup_frames, monkeypatch) -> None:
    """Every output of perceive as with the former forms, bit for bit; the table's and the
    arms' voxels the same points in another order. An object's refined mask lies in the
    window its occlusion is found in (checked on the full refined image)."""
    ours = [perceive(frame, CONFIG) for frame in setup_frames]
    refined = []
    refine, occluded = clouds.refine_masks, occlusion.occluded_fraction

    def recorded(*args, **kwargs):
        refined.append(refine(*args, **kwargs))
        return refined[-1]

    def whole_mask(depth, mask, margin_m, occluders=None, within=None):
        label = np.unique(refined[-1][within][mask])
        assert len(label) == 1
        full = refined[-1] == label[0]
        assert full.sum() == mask.sum()  # no pixel of it outside the window
        return occluded(depth, full, margin_m, occluders)

    monkeypatch.setattr(clouds, "_world_points", former_world_points)
    monkeypatch.setattr(clouds, "voxel_grid", open3d_voxels)
    monkeypatch.setattr(clouds, "refine_masks", recorded)
    monkeypatch.setattr(clouds, "occluded_fraction", whole_mask)
    reordered = 0
    for frame, seen in zip(setup_frames, ours, strict=True):
        former = perceive(frame, CONFIG)
        assert seen.table_height == former.table_height
        for part in (
            "object_clouds",
            "object_centres",
            "object_yaw",
            "object_half_extents",
            "object_occlusion",
            "gripper_clouds",
            "gripper_centres",
        ):
            assert getattr(seen, part).keys() == getattr(former, part).keys()
            for key, value in getattr(seen, part).items():
                np.testing.assert_array_equal(value, getattr(former, part)[key])
        np.testing.assert_array_equal(np.unique(seen.labels), np.unique(former.labels))
        for label in np.unique(former.labels).tolist():
            a = seen.scene_cloud[seen.labels == label]
            b = former.scene_cloud[former.labels == label]
            if label in CONFIG.cloud.unfiltered_labels:
                np.testing.assert_array_equal(in_order(a), in_order(b))
                reordered += not np.array_equal(a, b)
            else:
                np.testing.assert_array_equal(a, b)
    assert reordered > 0  # the numpy grid ran (its order is not open3d's)


def test_the_voxel_grid_keeps_open3ds_points() -> None:
    """voxel_grid: open3d's voxels bit for bit, as sets, on random clouds dense and sparse
    (the sparse ones by open3d itself), points on the voxels' bounds among them."""
    rng = np.random.default_rng(11)
    dense = sparse = 0
    for _ in range(60):
        voxel = float(rng.choice([0.003, 0.006, 0.01]))
        n = int(rng.integers(1, 5000))
        spread = rng.choice([0.02, 0.3, 2.0])
        points = rng.uniform(-spread, spread, (n, 3))
        points[: n // 4] = np.round(points[: n // 4] / voxel) * voxel  # on the bounds
        ours = clouds.voxel_grid(points, voxel)
        np.testing.assert_array_equal(in_order(ours), in_order(open3d_voxels(points, voxel)))
        cells = np.prod(np.ptp(points, axis=0) / voxel + 2)
        dense += cells <= 4 * n
        sparse += cells > 16 * n
    assert dense > 10 and sparse > 10
    assert clouds.voxel_grid(np.empty((0, 3)), 0.01).shape == (0, 3)


def test_an_objects_occlusion_in_a_window_is_its_occlusion(setup_frames) -> None:
    """occluded_fraction of a window's mask (any window holding the object, at the image's
    border too) is that of the whole image's mask."""
    rng = np.random.default_rng(3)
    checked = 0
    for frame in setup_frames[::3]:
        labels = np.asarray(frame.labels)
        arms = np.isin(labels, [Label.ROBOT, Label.GRIPPER_LEFT, Label.GRIPPER_RIGHT])
        boxes = find_objects(labels)
        for lab in CONFIG.cloud.object_labels:
            if lab > len(boxes) or boxes[lab - 1] is None:
                continue
            rows, cols = boxes[lab - 1]
            for _ in range(3):
                grow = rng.integers(0, 40, 4)
                window = (
                    slice(max(rows.start - grow[0], 0), rows.stop + grow[1]),
                    slice(max(cols.start - grow[2], 0), cols.stop + grow[3]),
                )
                whole = occlusion.occluded_fraction(frame.depth, labels == lab, 0.005, arms)
                part = occlusion.occluded_fraction(
                    frame.depth, labels[window] == lab, 0.005, arms, window
                )
                assert part == whole
                checked += 1
    assert checked > 30
