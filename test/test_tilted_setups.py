"""The `tilted` setups (handoff: the cube, insertion: the peg, leaning on a fixed bar): what they
draw (svip.cell.setups `lean:`), that the leaning object comes to rest on its support in the
cell (a setup's settle_s), and what the handoff's learned grasp generator does with the tilted
cube's cloud."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from svip.cell.env import Cell
from svip.cell.objects import object_registry
from svip.cell.reward import contact_pairs
from svip.cell.setups import ObjectPose, _lean_pose, sample_setup, setup_entry

# (task, the leaning object, its support)
TILTED = [("handoff", "cube", "wedge"), ("insertion", "peg", "block")]
SEEDS = range(7000, 7040)


def true_rotation(cell: Cell, obj: str) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, cell.object_state(obj).quaternion)
    return R.reshape(3, 3)


def tilt_deg(R: np.ndarray) -> float:
    """The angle of the object's z axis from the vertical."""
    return math.degrees(math.acos(float(np.clip(R[2, 2], -1.0, 1.0))))


def test_an_object_pose_quaternion_is_its_rotation() -> None:
    pose = ObjectPose(0.1, 0.5, yaw=0.7, z=0.03, pitch=-0.4, roll=0.25)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, pose.quaternion())
    assert np.allclose(R.reshape(3, 3), pose.rotation(), atol=1e-12)
    assert pose.tilted and not ObjectPose(0.1, 0.5, 0.3).tilted
    flat = ObjectPose(0.0, 0.0, 0.3).quaternion()
    assert np.allclose(flat, [math.cos(0.15), 0.0, 0.0, math.sin(0.15)])


@pytest.mark.parametrize(("task", "obj", "support"), TILTED)
def test_tilted_draws_its_tilt_along_its_support_and_is_seeded(task, obj, support) -> None:
    lean = setup_entry("tilted", task)["objects"][obj]["lean"]
    low, high = (float(v) for v in lean["tilt"])
    assert math.radians(15.0) <= low < high <= math.radians(40.0)
    bar = object_registry()[support]
    tilts = []
    for seed in SEEDS:
        placement = sample_setup("tilted", seed, task=task)
        assert placement == sample_setup("tilted", seed, task=task)  # reproducible
        assert placement.fixtures == (support,) and placement.settle_s > 0
        pose = placement.pose(obj)
        tilts.append(-pose.pitch)
        assert low <= -pose.pitch <= high and pose.roll == 0.0
        assert pose.yaw == pytest.approx(0.0, abs=1e-12)  # its x axis toward the bar (+x)
        # beside the bar (on its -x side), within its length
        assert pose.x < bar.added.position[0] - bar.shape.half_extents[1]
        assert abs(pose.y - bar.added.position[1]) <= 0.08 + 1e-12
    # the tilt is drawn, not fixed: it spreads over its range
    assert len(set(tilts)) == len(tilts)
    assert min(tilts) < low + 0.25 * (high - low) and max(tilts) > high - 0.25 * (high - low)
    assert sample_setup("tilted", 7000, task=task) != sample_setup("tilted", 7001, task=task)


@pytest.mark.parametrize(("task", "obj", "support"), TILTED)
def test_the_leaning_object_comes_to_rest_on_its_support(task, obj, support) -> None:
    """At the placements of the least and the most tilt among 40 seeds: after the reset's
    settling the object lies as drawn (tilt within 0.3 deg, 1 mm), touching the table and the
    bar, and it stays there while the arms hold the start pose for 2 s."""
    by_tilt = sorted(SEEDS, key=lambda s: sample_setup("tilted", s, task=task).pose(obj).pitch)
    cell = Cell(task=task)
    for seed in (by_tilt[0], by_tilt[-1]):
        placement = cell.reset("tilted", seed)
        geom = {n: set(cell.object_geom_ids(n)) for n in (obj, support)}  # the setup's scene
        table = cell.model.geom("table").id
        assert cell.time == 0.0 and cell.step_count == 0  # settled before the episode
        pose = placement.pose(obj)
        R = true_rotation(cell, obj)
        assert tilt_deg(R) == pytest.approx(math.degrees(-pose.pitch), abs=0.3)
        drawn = np.array([pose.x, pose.y, pose.z])
        assert np.linalg.norm(cell.object_state(obj).position - drawn) < 1e-3
        touching = set()
        for a, b in contact_pairs(cell.data):
            for g in (a, b):
                other = b if g == a else a
                if g in geom[obj]:
                    touching.add(other)
        assert table in touching and touching & geom[support], (seed, touching)
        start = cell.object_state(obj).position
        for _ in range(100):
            cell.step(cell.start_command)
        assert np.linalg.norm(cell.object_state(obj).position - start) < 5e-4
        assert tilt_deg(true_rotation(cell, obj)) == pytest.approx(tilt_deg(R), abs=0.2)


def test_a_tilt_its_support_cannot_hold_is_refused() -> None:
    objects = object_registry()
    rng = np.random.default_rng(0)
    lean = {"support": "wedge", "side": 1, "along": [0.0, 0.0]}
    # 10 deg: the 8 mm bar would touch the cube's face 46 mm along it (its face is 40 mm)
    with pytest.raises(ValueError, match="tip back or slip off"):
        _lean_pose(rng, "cube", {**lean, "tilt": [0.17, 0.17]}, objects, "test")
    # the peg on the 8 mm bar at 30 deg: touched 16 mm along it, short of its middle
    with pytest.raises(ValueError, match="tip back or slip off"):
        _lean_pose(rng, "peg", {**lean, "tilt": [0.52, 0.52]}, objects, "test")
    with pytest.raises(ValueError, match="fixed solid box"):
        _lean_pose(rng, "cube", {**lean, "support": "bin", "tilt": [0.4, 0.4]}, objects, "t")
    with pytest.raises(ValueError, match="side must be -1 or 1"):
        _lean_pose(rng, "cube", {**lean, "side": 0, "tilt": [0.4, 0.4]}, objects, "test")
