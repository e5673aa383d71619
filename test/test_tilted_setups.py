"""The `tilted` setups (handoff: the cube, insertion: the peg, leaning on a fixed bar): what they
draw (svip.cell.setups `lean:`), that the leaning object comes to rest on its support in the
cell (a setup's settle_s), that perception keeps a leaning object's raised end, and what the
handoff's learned grasp generator does with the tilted cube's cloud."""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from svip.cell.bridge import CellBridge
from svip.cell.env import Cell
from svip.cell.objects import object_registry
from svip.cell.reward import contact_pairs
from svip.cell.setups import ObjectPose, _lean_pose, sample_setup, setup_entry
from svip.execution.cell import InProcessCell
from svip.learning.skill_models import LearnedSkillModels
from svip.perception.clouds import refine_masks
from svip.perception.labels import Label
from svip.perception.settings import load_perception_config

# (task, the leaning object, its support)
TILTED = [("handoff", "cube", "wedge"), ("insertion", "peg", "block")]
SEEDS = range(7000, 7040)


# The ramp as the tilted setups were measured with (config/perception.yaml's ramp_step_m is 0,
# off, since it had a flat scene's moved peg perceived 14 cm low: test_world_faults)
RAMP_STEP_M = 0.005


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


def test_a_resting_mask_keeps_its_ramp_above_its_model_not_a_step() -> None:
    """refine_masks: of a resting peg's mask (model 2 cm high), the pixels higher than its
    model are kept where they rise from it pixel by pixel (a leaning peg's raised end, 2 mm a
    pixel up to 7.5 cm), and cut where they stand a step higher (a gripper 6 cm up that the mask
    bled onto); with ramp_step_m 0 both are cut, as before."""
    params = replace(load_perception_config().cloud, ramp_step_m=RAMP_STEP_M)
    peg = object_registry().label_of("peg")
    labels = np.full((40, 80), int(Label.TABLE), dtype=np.uint8)
    heights = np.zeros(labels.shape)
    labels[15:25, 10:70] = peg
    heights[15:25, 10:40] = 0.015  # the part lying low
    heights[15:25, 40:70] = 0.015 + 0.002 * np.arange(1, 31)  # rising to 0.075
    labels[10:15, 20:30] = peg  # bled onto a gripper above its low part
    heights[10:15, 20:30] = 0.06
    valid = np.ones(labels.shape, dtype=bool)
    out = refine_masks(labels, heights, valid, params)
    assert (out[15:25, 10:70] == peg).all()  # the ramp kept, all of it
    assert (out[10:15, 20:30] == Label.BACKGROUND).all()  # the step cut
    flat = refine_masks(labels, heights, valid, replace(params, ramp_step_m=0.0))
    top = 2 * params.model_of("peg").half_extents[2] + params.table_clearance_m
    assert (flat[15:25][heights[15:25] > top] == Label.BACKGROUND).all()


def test_the_tilted_peg_is_perceived_along_its_length() -> None:
    """Ideal perception of the tilted insertion's first frames: the peg's cloud spans its
    length (its raised end is not cut at its model's height) and its box centre lies within
    5 mm of the true centre (45 mm off at seed 7005 before the ramp was kept)."""
    config = load_perception_config()
    ramped = replace(config, cloud=replace(config.cloud, ramp_step_m=RAMP_STEP_M))
    for seed in (7000, 7005):
        bridge = CellBridge("tilted", seed, task="insertion", perception=ramped)
        scene, _ = InProcessCell(bridge, seed=seed).observe()
        peg = scene.objects["peg"]
        state = bridge.cell.object_state("peg")
        along = (peg.cloud - state.position) @ true_rotation(bridge.cell, "peg")[:, 0]
        assert along.max() - along.min() > 0.1, seed
        assert np.linalg.norm(peg.centre - state.position) < 0.005, seed


def test_the_tilted_pegs_lean_is_perceived_and_a_flat_pegs_is_not() -> None:
    """Realistic perception of the tilted insertion's first frames: the peg's perceived frame
    is pitched by its lean (PerceivedObject.pitch, read from the top of its cloud: within 3
    deg of the simulator's on these seeds), so that the planner's grasps can lie in its frame
    as the demonstrated ones do; the socket lying flat beside it, and both parts of the flat
    `id` setup, keep upright four-number poses (their plans unchanged)."""
    config = load_perception_config()
    ramped = replace(config, cloud=replace(config.cloud, ramp_step_m=RAMP_STEP_M))
    profile = config.profile("realistic")
    for setup, seed in (("tilted", 7001), ("tilted", 7005), ("id", 7000)):
        bridge = CellBridge(setup, seed, task="insertion", perception=ramped)
        try:
            scene, _ = InProcessCell(bridge, profile=profile, seed=seed).observe()
            peg, socket = scene.objects["peg"], scene.objects["socket"]
            assert socket.pitch == 0.0 and socket.pose.shape == (4,), (setup, seed)
            if setup == "id":
                assert peg.pitch == 0.0 and peg.pose.shape == (4,), seed
                continue
            R = true_rotation(bridge.cell, "peg")
            axis = np.array([math.cos(peg.yaw), math.sin(peg.yaw)])
            rise = math.degrees(math.asin(R[2, 0])) * np.sign(R[:2, 0] @ axis)
            assert rise > 15.0
            assert abs(-math.degrees(peg.pitch) - rise) < 3.0, (seed, peg.pitch, rise)
            assert peg.pose.shape == (6,)
        finally:
            bridge.close()


def test_the_handoff_grasps_follow_the_tilt_given_the_cubes_up_not_the_worlds() -> None:
    """The handoff's learned tau generator on the tilted cube's perceived cloud (ideal, seed
    7000: 33 deg): conditioned on the world's up, as the planner's streams
    condition it, its grasps come straight down (the approach within 5 deg of vertical, off the
    cube's nearest face normal by about the tilt); conditioned on the cube's own up (its axis
    nearest the vertical, the simulator's) they follow the tilt (the approach within 8 deg of
    a face normal): SE(3) equivariance in cloud and up together, which the perceived
    upright box frames of the planner do not use."""
    models = LearnedSkillModels.load("config/skills/handoff/models", "handoff")

    def off(a: np.ndarray, b: np.ndarray) -> float:
        return math.degrees(math.acos(min(1.0, abs(float(a @ b)))))

    for seed in (7000,):
        bridge = CellBridge("tilted", seed, task="handoff")
        scene, _ = InProcessCell(bridge, seed=seed).observe()
        R = true_rotation(bridge.cell, "cube")
        k = int(np.argmax(np.abs(R[2])))
        up = R[:, k] * np.sign(R[2, k])
        tilt = math.degrees(math.acos(float(up[2])))
        assert tilt > 15.0
        cloud = scene.objects["cube"].cloud
        for given, vertical_deg, face_deg in ((None, (0.0, 5.0), None), (up, None, (0.0, 8.0))):
            taus = models.sample_tau("cube", cloud, 8, seed, up=given)
            approach = taus[:, -1, :3, 0]  # the gripper's x: out between the fingers
            face = np.median([min(off(a, R[:, j]) for j in range(3)) for a in approach])
            down = np.median([off(a, np.array([0.0, 0.0, 1.0])) for a in approach])
            if vertical_deg is not None:  # the world's up: straight down, the tilt off a face
                assert down <= vertical_deg[1] and face >= 0.7 * tilt, (seed, down, face)
            else:  # the cube's up: along a face normal, the tilt off the vertical
                assert face <= face_deg[1] and down >= 0.7 * tilt, (seed, down, face)


class _SetDown(Exception):
    """Stops the trial once the plan's place-level of the leaning peg has run."""


def test_the_leaning_peg_picked_is_set_down_level_by_the_plans_place_level() -> None:
    """SViP in process on the tilted insertion (realistic, dev seed 7001, the ramp): the plan
    picks the peg in its perceived, pitched frame and sets it down level (place-level, its
    pose from sample-level-placement: planner.yaml leaning_set_down_shift_m toward its low
    end); the executive runs that step like any other, and the plan's next step (the pick
    again) starts. The simulator, as referee, finds the peg level on the table, off the bar,
    within the place tolerance of the plan's pose."""
    from svip.evaluation.svip_agent import SViPAgent
    from svip.execution.executive import ExecutionResult, Executive
    from svip.learning.fitting import use_configured_threads
    from svip.skills.effects import load_effects
    from svip.skills.registry import find_skills

    use_configured_threads()
    skills = find_skills()
    learned = LearnedSkillModels.load(skills.get("insert").models_dir)
    effects = load_effects([skills.get("insert").path])
    agent = SViPAgent.from_models(learned, {"insert": learned.policy("insert")}, effects, skills)
    config = load_perception_config()
    ramped = replace(config, cloud=replace(config.cloud, ramp_step_m=RAMP_STEP_M))
    seed = 7001
    bridge = CellBridge("tilted", seed, on_limit="clip", task="insertion", perception=ramped)
    said: list[str] = []

    def hear(text: str) -> None:
        said.append(text)
        if text.startswith("executing") and "executing place-level(right,peg)" in said[:-1]:
            raise _SetDown(text)

    try:
        start = bridge.cell.object_state("peg").position.copy()
        assert tilt_deg(true_rotation(bridge.cell, "peg")) > 15.0
        cell = InProcessCell(bridge, profile=config.profile("realistic"), seed=seed)
        executive = Executive(agent.planner, cell, agent.policies, on_event=hear, effects=effects)
        result = ExecutionResult(False, "")
        with pytest.raises(_SetDown):
            executive.run(goal="(DoneBiOp insert)", seed=seed, time_limit=60.0, result=result)
        assert not [t for t in said if t.startswith("step failed")], said
        plans = [t for t in said if t.startswith("plan (")]
        assert len(plans) == 1 and "pick(right,peg) place-level(right,peg)" in plans[0], said
        assert said[-1] == "executing pick(right,peg)", said
        for _ in range(50):  # 1 s: the let-go peg comes to rest
            bridge.step()
        peg = bridge.cell.object_state("peg")
        R = true_rotation(bridge.cell, "peg")
        assert tilt_deg(R) < 5.0, said
        assert peg.position[2] < 0.015  # on the table, not on the bar (36.8 mm)
        assert np.linalg.norm(peg.position[:2] - start[:2]) > 0.04
        (level,) = [s for s in result.plans[0].steps if s.action == "place-level"]
        planned = np.asarray(level.values["?p"])
        assert np.linalg.norm(peg.position[:2] - planned[:2]) < 0.04, (peg.position, planned)
    finally:
        bridge.close()
