"""Perception profiles (svip.perception.profiles): loading and its errors, and each corruption
of the realistic profile doing what it says, reproducibly per seed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from svip.cell.bridge import CellBridge
from svip.cell.objects import object_registry
from svip.perception.camera import Frame
from svip.perception.clouds import backproject, perceive
from svip.perception.labels import Label
from svip.perception.noise import NoiseParams
from svip.perception.profiles import (
    ExtrinsicsError,
    PerceptionProfile,
    SegmentationErrors,
    TrialCamera,
    parse_profiles,
    segmentation_errors,
)
from svip.perception.settings import load_perception_config

PEG = object_registry().label_of("peg")
OBJECTS = (PEG, object_registry().label_of("socket"))


@pytest.fixture(scope="module")
def config():
    return load_perception_config()


def test_the_shipped_profiles_load(config) -> None:
    ideal, realistic = config.profile("ideal"), config.profile("realistic")
    assert not ideal.depth_noise and ideal.segmentation is None and ideal.extrinsics is None
    assert ideal.latency_s == 0
    assert realistic.depth_noise and realistic.segmentation.ring_px == (1, 3)
    assert 0 < realistic.segmentation.miss_prob < 0.1
    assert realistic.extrinsics.max_translation_m == pytest.approx(0.003)
    assert realistic.extrinsics.max_rotation_deg == pytest.approx(0.3)
    assert 0.01 <= realistic.latency_s <= 0.1


@pytest.mark.parametrize(
    ("mapping", "message"),
    [
        ({"ideal": {}, "realistic": {"latency": 0.1}}, "unknown keys ['latency']"),
        ({"ideal": {}}, "missing ['realistic']"),
        ({"ideal": {}, "realistic": {}, "noisy": {}}, "unknown keys ['noisy']"),
        ({"ideal": {}, "realistic": {"latency_s": -0.1}}, "latency_s must be >= 0"),
        ({"ideal": {}, "realistic": {"depth_noise": "yes"}}, "depth_noise: expected true"),
        (
            {"ideal": {}, "realistic": {"segmentation": {"ring_px": [3, 1]}}},
            "ring_px must be [min, max]",
        ),
        (
            {"ideal": {}, "realistic": {"segmentation": {"ring_px": 2}}},
            "ring_px: expected [min, max]",
        ),
        (
            {"ideal": {}, "realistic": {"segmentation": {"miss_prob": 1.5}}},
            "miss_prob must be in [0, 1]",
        ),
        (
            {"ideal": {}, "realistic": {"extrinsics": {"max_shift_m": 0.1}}},
            "profiles.realistic.extrinsics: unknown keys ['max_shift_m']",
        ),
        ({"ideal": {}, "realistic": {"segmentation": 3}}, "expected a mapping"),
    ],
)
def test_bad_profiles_are_named(mapping, message) -> None:
    with pytest.raises(ValueError) as err:
        parse_profiles(mapping)
    assert message in str(err.value)


def test_an_unknown_profile_name_lists_the_known_ones(config) -> None:
    with pytest.raises(ValueError, match=r"unknown perception profile 'fancy' \(known: ideal"):
        config.profile("fancy")


def _table_with_box(rows=slice(20, 30), cols=slice(30, 50)) -> np.ndarray:
    labels = np.full((60, 80), Label.TABLE, np.uint8)
    labels[rows, cols] = PEG
    labels[:, :3] = Label.GRIPPER_LEFT  # something else in view, never taken by erosion
    return labels


@pytest.mark.parametrize("ring", [1, 2, 3])
def test_a_mask_grows_or_shrinks_by_its_ring(ring) -> None:
    labels = _table_with_box()  # 10 x 20 pixels
    errors = SegmentationErrors(ring_px=(ring, ring), miss_prob=0.0)
    rng = np.random.default_rng(0)
    areas = set()
    for _ in range(20):
        out = segmentation_errors(labels, OBJECTS, errors, rng)
        area = int((out == PEG).sum())
        areas.add(area)
        if area > 200:  # dilated: the ring takes table pixels, the peg keeps its own
            assert np.all(out[labels == PEG] == PEG)
        else:  # eroded: the ring is given back to the table
            assert np.all(out[(labels == PEG) & (out != PEG)] == Label.TABLE)
        assert np.all(out[:, :3] == Label.GRIPPER_LEFT)
    assert areas == {(10 + 2 * ring) * (20 + 2 * ring), (10 - 2 * ring) * (20 - 2 * ring)}


def test_objects_are_missed_at_the_miss_rate() -> None:
    labels = _table_with_box()
    errors = SegmentationErrors(ring_px=(0, 0), miss_prob=0.2)
    rng = np.random.default_rng(1)
    missed = [
        not (segmentation_errors(labels, OBJECTS, errors, rng) == PEG).any() for _ in range(2000)
    ]
    assert np.mean(missed) == pytest.approx(0.2, abs=0.03)


def _frame(stamp: float = 0.0) -> Frame:
    depth = np.full((60, 80), 0.8, np.float32)
    K = np.array([[70.0, 0, 39.5], [0, 70.0, 29.5], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.0, 0.6, 0.8]
    return Frame(depth, _table_with_box(), K, T, stamp, "top")


def test_the_calibration_error_moves_the_cloud_rigidly_within_its_bounds() -> None:
    error = ExtrinsicsError(max_translation_m=0.003, max_rotation_deg=0.3)
    profile = PerceptionProfile("test", extrinsics=error)
    frame = _frame()
    true_points, _ = backproject(frame.depth, frame.K, frame.T_world_cam)
    reach = np.linalg.norm(true_points - frame.T_world_cam[:3, 3], axis=1)
    for seed in range(20):
        camera = TrialCamera(profile, NoiseParams(), OBJECTS, seed)
        delivered = camera.deliver(frame)
        D = camera.extrinsics_offset
        shift = float(np.linalg.norm(D[:3, 3]))
        angle = math.degrees(math.acos(np.clip((np.trace(D[:3, :3]) - 1) / 2, -1, 1)))
        assert 0 <= shift <= 0.003 and 0 <= angle <= 0.3
        # the image is the true camera's; perception back-projects with the calibrated pose
        assert np.array_equal(delivered.depth, frame.depth)
        np.testing.assert_allclose(delivered.T_world_cam, frame.T_world_cam @ D)
        seen, _ = backproject(delivered.depth, delivered.K, delivered.T_world_cam)
        moved = np.linalg.norm(seen - true_points, axis=1)
        # every point moves by at most the shift plus the turn over its distance
        assert np.all(moved <= shift + math.radians(angle) * reach + 1e-9)
        M = frame.T_world_cam @ D @ np.linalg.inv(frame.T_world_cam)  # true -> perceived
        np.testing.assert_allclose(seen, true_points @ M[:3, :3].T + M[:3, 3], atol=1e-9)
    # fixed per trial: the same seed gives the same offset however many frames were taken
    a = TrialCamera(profile, NoiseParams(), OBJECTS, 7)
    for _ in range(3):
        a.deliver(frame)
    b = TrialCamera(profile, NoiseParams(), OBJECTS, 7)
    np.testing.assert_array_equal(a.extrinsics_offset, b.extrinsics_offset)
    c = TrialCamera(profile, NoiseParams(), OBJECTS, 8)
    assert not np.allclose(a.extrinsics_offset, c.extrinsics_offset)


def test_realistic_frames_are_reproducible_per_seed(config) -> None:
    realistic = config.profile("realistic")
    frame = _frame()

    def frames(seed: int) -> list[Frame]:
        camera = config.trial_camera(realistic, seed)
        return [camera.deliver(frame) for _ in range(4)]

    a, b, c = frames(3), frames(3), frames(4)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.depth, y.depth) and np.array_equal(x.labels, y.labels)
    assert any(not np.array_equal(x.depth, z.depth) for x, z in zip(a, c, strict=True))
    assert not np.array_equal(a[0].depth, frame.depth)  # the depth noise is on


def test_latency_delivers_the_frame_taken_that_long_ago() -> None:
    bridge = CellBridge("id", 3, on_limit="clip")
    try:
        action = bridge.cell.start_command.copy()
        taken = [bridge.capture()]
        for _ in range(6):
            action[0] += 0.02  # the left waist turns: every frame differs
            bridge.submit_action(action)
            bridge.step()
            taken.append(bridge.capture())

        def nearest(frame: Frame) -> int:
            # the live render after a step shows the poses of its last physics substep
            # (2 ms before the step's end), so a past frame matches its time's to a few pixels
            return int(np.argmin([np.abs(frame.depth - t.depth).mean() for t in taken]))

        late = bridge.capture(0.06)  # 3 control steps of 0.02 s
        assert late.stamp == pytest.approx(taken[3].stamp)
        assert nearest(late) == 3
        assert np.mean(late.labels != taken[3].labels) < 0.002
        assert nearest(bridge.capture(10.0)) == 0  # before the reset: the reset state
        profile = PerceptionProfile("late", latency_s=0.06)
        camera = TrialCamera(profile, NoiseParams(), OBJECTS, 0)
        assert nearest(camera.capture(bridge.capture)) == 3
        with pytest.raises(ValueError, match="age_s must be >= 0"):
            bridge.capture(-0.1)
    finally:
        bridge.close()


def test_perception_undoes_mask_errors_of_resting_objects(config) -> None:
    """A mask dilated onto the table or eroded by 1-3 px still gives the object's box."""
    bridge = CellBridge("xyh-ood", 3, on_limit="clip")
    try:
        frame = bridge.capture()
    finally:
        bridge.close()
    ideal = perceive(frame, config)
    for ring in (1, 2, 3):
        profile = PerceptionProfile("masks", segmentation=SegmentationErrors((ring, ring), 0.0))
        camera = TrialCamera(profile, NoiseParams(), config.cloud.object_labels, ring)
        for _ in range(4):
            seen = perceive(camera.deliver(frame), config)
            for name in ("peg", "socket"):
                if seen.object_centres[name] is None:
                    assert name == "peg" and ring >= 2  # 4 px wide: eroded away
                    continue
                offset = np.linalg.norm(seen.object_centres[name] - ideal.object_centres[name])
                assert offset < 0.005, (name, ring, offset)
                width = 2 * seen.object_half_extents[name][1]
                assert width == pytest.approx(2 * ideal.object_half_extents[name][1], abs=0.006)


def test_a_trials_segmenter_errs_on_its_tasks_objects_only() -> None:
    """Its errors are drawn per object and frame, seen or not: an object declared for another
    task (the handoff's cube) must not shift the insertion's draws (it did: the same seed's
    masks came out otherwise, and a trial that had succeeded failed)."""
    from svip.cell.bridge import CellBridge

    bridge = CellBridge("id", 0, on_limit="clip")
    registry = bridge.cell.cfg.objects
    camera = bridge.trial_camera(bridge.perception.profile("realistic"), 0)
    assert camera.objects == tuple(registry.label_of(o) for o in ("peg", "socket", "pole"))
    everything = bridge.perception.trial_camera(bridge.perception.profile("realistic"), 0)
    assert registry.label_of("cube") in everything.objects
