"""Segmentation of synthetic insertion demonstrations (noisy and truncated) into the skeleton,
the bimanual segment's graphs and time sets, decision variables and the SkillDataset."""

from __future__ import annotations

import dataclasses
import itertools
import json

import numpy as np
import pytest
from demo_synth import HALF, HOLDER, STEPS, synthetic_demo

from svip.scene_graph import (
    AT_CONF,
    AT_GRASP,
    CONTACT,
    Observation,
    SceneGraphBuilder,
    SegmentationError,
    build_sequence,
    load_scene_graph_config,
    segment,
)
from svip.scene_graph.dataset import JSON_NAME, NPZ_NAME, SkillDataset
from svip.scene_graph.decision_variables import decision_variables
from svip.scene_graph.draw import draw_sequence
from svip.skills import collect_skills

CFG = load_scene_graph_config()

# The 7-operation skeleton of an insertion demonstration (the ID plan of docs/evaluation.md): per
# arm a transit to the object, the pick (approach through the grasp) and the transfer to the
# start of the bimanual part, then the learned insertion. Arms in config order within a stage.
SKELETON = [
    "transit(left)",
    "pick(left,socket)",
    "transfer(left,socket)",
    "transit(right)",
    "pick(right,peg)",
    "transfer(right,peg)",
    "insert(left,right)",
]
NAMES = ["transit", "pick", "transfer", "transit", "pick", "transfer", "insert"]


def segmented(seed: int, noise: float = 1.0, steps: int = STEPS):
    obs = synthetic_demo(seed, noise, steps)
    seq = build_sequence(obs, SceneGraphBuilder(CFG))
    return obs, seq, segment(seq, obs, CFG)


@pytest.fixture(scope="module")
def demos():
    return {f"demo{s:02d}": segmented(s) for s in range(8)}


def test_every_noisy_demonstration_gives_the_seven_operation_skeleton(demos):
    for name, (_, seq, seg) in demos.items():
        assert seg.skeleton() == SKELETON, name
        assert seg.names() == NAMES
        assert not seg.incomplete
        assert 3 <= len(seq.events) <= 4, name  # G0, both grasps (together or apart), contact


def test_the_skeleton_without_noise():
    assert segmented(3, noise=0.0)[2].skeleton() == SKELETON


# 22 seeds beyond the module's 8: thirty noisy demonstrations in all, each with its own
# placements, drop-outs and lost frames (each costs about a second to build; fifty made this
# the module's slowest test)
@pytest.mark.slow
def test_thirty_demonstrations_give_the_same_skeleton():
    for seed in range(8, 30):
        assert segmented(seed)[2].skeleton() == SKELETON, seed


def test_operations_tile_each_arm_in_time(demos):
    _, _, seg = demos["demo00"]
    for arm in CFG.arms:
        ops = [op for op in seg.operations if op.arms == (arm,)]
        assert ops[0].start == 0
        assert all(a.end == b.start for a, b in itertools.pairwise(ops))
        assert ops[-1].end == seg.bimanual[0].t_mid[0]
    assert seg.operations[-1].end == STEPS


def test_bimanual_segment_graphs_and_time_sets(demos):
    for name, (_, seq, seg) in demos.items():
        (bi,) = seg.bimanual
        assert bi.skill == "insert" and bi.arms == ("left", "right")
        assert bi.objects == ("socket", "peg")
        assert bi.t_pre[0] < bi.t_pre[1] == bi.t_mid[0] < bi.t_mid[1] == STEPS
        assert bi.t_eff == (STEPS, STEPS) and bi.ends_in_contact and bi.g_eff is None
        # the coordination starts the mid before any contact: meet at +-0.1 m at step 285
        assert 270 <= bi.t_mid[0] <= 300, name
        assert bi.t_mid[0] < bi.contact_onset < 340, name
        assert bi.g_pre.structure() == {
            ("table", "left", AT_CONF),
            ("table", "right", AT_CONF),
            ("left", "socket", AT_GRASP),
            ("right", "peg", AT_GRASP),
        }
        assert bi.g_mid.structure() == bi.g_pre.structure() | {("peg", "socket", CONTACT)}
        assert seq.frames[bi.t_pre[0]].structure() == bi.g_pre.structure()


@pytest.mark.parametrize("steps", [0, 1, 60, 150, 205, 250, 300, 316, 330])
def test_truncated_demonstrations_give_a_shorter_skeleton_or_a_clear_error(steps):
    if steps == 0:
        with pytest.raises(SegmentationError, match="no observations"):
            segmented(5, steps=0)
        return
    _, _, seg = segmented(5, steps=steps)
    skeleton = seg.skeleton()
    assert skeleton == [s for s in SKELETON if s in skeleton]  # a sub-sequence, in order
    assert len(skeleton) <= 7
    if steps <= 150:
        assert skeleton == [] and {op.kind for op in seg.incomplete} == {"transit"}
    elif steps <= 300:  # both grasped, still transferring (or too briefly coordinating)
        assert seg.names() == ["transit", "pick", "transit", "pick"]
        assert {op.kind for op in seg.incomplete} == {"transfer"}
    elif steps == 316:  # coordinating for a while, no contact yet: the insertion is unfinished
        assert seg.names() == NAMES[:6]
        assert [op.label for op in seg.incomplete] == ["insert(left,right)"]
    else:
        assert skeleton == SKELETON


def test_every_truncation_point_segments_without_crashing():
    obs = synthetic_demo(6)
    lengths = []
    for steps in range(1, STEPS + 1, 7):
        seg = segment(build_sequence(obs[:steps], SceneGraphBuilder(CFG)), obs[:steps], CFG)
        lengths.append(len(seg.skeleton()))
    assert lengths == sorted(lengths)
    assert lengths[-1] == 7


def test_mismatched_observations_are_an_error():
    obs, seq, _ = segmented(1, steps=50)
    with pytest.raises(SegmentationError, match="observations for a sequence"):
        segment(seq, obs[:10], CFG)


def test_decision_variables(demos):
    obs, seq, seg = demos["demo02"]
    picks, bimanual = decision_variables("demo02", seq, seg, obs, CFG)
    assert [(p.arm, p.obj) for p in picks] == [("left", "socket"), ("right", "peg")]
    dv = CFG.decision_variables
    for p in picks:
        assert p.tau_object.shape == (dv.trajectory_length, 7) == p.tau_world.shape
        assert p.cloud.shape == (dv.cloud_points, 3)
        # the approach comes down to the object: from up to the radius away to the grasp
        dist = np.linalg.norm(p.tau_object[:, :3], axis=1)
        assert dist[0] > 0.05 and dist[-1] < 0.01
        assert np.linalg.norm(p.grasp[:3]) < 0.01
        assert np.allclose(np.linalg.norm(p.tau_object[:, 3:], axis=1), 1.0)
        centre = p.object_pose[:3]
        assert np.all(np.abs(p.cloud - centre) <= HALF[p.obj] + 0.01)
    (b,) = bimanual
    assert b.q_pre.shape == (12,) == b.q_eff.shape
    assert b.q_pre_window.shape == (b.t_pre[1] - b.t_pre[0], 12)
    assert np.allclose(b.q_pre, obs[b.t_mid[0]].both_arm_joints())
    assert not np.allclose(b.q_pre, b.q_eff)  # the arms moved during the insertion
    assert b.ends_in_contact


def test_skill_dataset_round_trip_and_corruption(demos, tmp_path):
    data = SkillDataset()
    for name, (obs, seq, seg) in sorted(demos.items())[:3]:
        data.add(name, seg.skeleton(), *decision_variables(name, seq, seg, obs, CFG))
    data.write(tmp_path)
    back = SkillDataset.read(tmp_path)
    assert back.skeletons == data.skeletons
    assert len(back.picks) == 6 and len(back.bimanual) == 3
    for a, b in zip(data.picks, back.picks, strict=True):
        assert (a.demo, a.arm, a.obj) == (b.demo, b.arm, b.obj)
        assert np.allclose(a.tau_object, b.tau_object) and np.allclose(a.cloud, b.cloud)
    for a, b in zip(data.bimanual, back.bimanual, strict=True):
        assert np.allclose(a.q_pre_window, b.q_pre_window) and a.t_mid == b.t_mid
        assert a.structures == b.structures
        assert a.end_grasps == b.end_grasps == {}  # the insertion ends holding nothing new
    # a grasp a skill ends with (the handoff's taker) is kept, as "arm/object"
    taker = np.array([0.01, -0.018, 0.0, 1.0, 0.0, 0.0, 0.0])
    data.bimanual[0] = dataclasses.replace(data.bimanual[0], end_grasps={"left/o1": taker})
    data.write(tmp_path / "taker")
    back = SkillDataset.read(tmp_path / "taker")
    assert np.allclose(back.bimanual[0].end_grasps["left/o1"], taker)
    meta = json.loads((tmp_path / JSON_NAME).read_text())
    assert meta["skeletons"]["demo00"] == SKELETON
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind
    with pytest.raises(ValueError, match="already in the dataset"):
        data.add("demo00", [], [], [])
    (tmp_path / NPZ_NAME).write_bytes(b"truncated")
    with pytest.raises(ValueError, match="sha256"):
        SkillDataset.read(tmp_path)
    with pytest.raises(ValueError, match="not found"):
        SkillDataset.read(tmp_path / "missing")


def test_skills_from_many_demonstrations(demos):
    segs = {name: seg for name, (_, _, seg) in demos.items()}
    (skill,) = collect_skills(segs)
    assert skill.name == "insert" and skill.ends_in_contact
    assert skill.objects == ("socket", "peg") and len(skill.demonstrations) == len(segs)
    _, _, short = segmented(4, steps=330)
    _, _, other = segmented(4, noise=0.0)
    object.__setattr__(other.bimanual[0], "objects", ("peg", "socket"))  # a disagreeing demo
    with pytest.raises(ValueError, match="disagree"):
        collect_skills({**segs, "odd": other, "short": short})


def test_draw_sequence(demos, tmp_path):
    _, seq, _ = demos["demo01"]
    path = draw_sequence(seq, tmp_path / "seq.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size > 10_000


def test_holder_facts_of_the_synthetic_demo():
    # the cell's facts the skeleton relies on: left holds the socket, right the peg
    assert HOLDER == {"left": "socket", "right": "peg"}


# -- a scripted episode in the simulated cell, seen through the depth camera ---------------------
def perceived_observation(cell, seen, cfg) -> Observation:
    """What the lead's wiring gives: perception for the objects, the joints for the grippers
    (p_H and its orientation by forward kinematics; the cell's gripper reading as opening)."""
    from svip.scene_graph.episodes import observation_of_robot

    q = cell.qpos()
    centres, clouds, yaw, half = {}, {}, {}, {}
    if seen is not None:
        for name in ("peg", "socket"):
            if seen.object_centres.get(name) is not None:
                centres[name] = seen.object_centres[name]
                clouds[name] = seen.object_clouds[name]
                yaw[name] = seen.object_yaw[name]
                half[name] = seen.object_half_extents[name]
    return observation_of_robot(cell.time, q, centres, yaw, half, clouds)


@pytest.mark.slow
def test_a_scripted_episode_in_the_simulated_cell():
    from svip.cell.env import InsertionCell
    from svip.demos.scripted import run_episode
    from svip.perception.camera import DepthCamera
    from svip.perception.clouds import perceive
    from svip.perception.settings import load_perception_config

    pcfg = load_perception_config()
    cell = InsertionCell()
    camera = DepthCamera(cell.model, pcfg.camera, pcfg.labels)
    observations = []

    def on_step(step: int, _action, _reward) -> None:
        seen = perceive(camera.capture(cell.data), pcfg) if step % 5 == 0 else None
        observations.append(perceived_observation(cell, seen, CFG))

    try:
        result = run_episode(cell, "id", 7, on_step=on_step)
    finally:
        camera.close()
    assert result.success
    seq = build_sequence(observations, SceneGraphBuilder(CFG))
    seg = segment(seq, observations, CFG)
    assert seg.skeleton() == SKELETON
    (bi,) = seg.bimanual
    assert bi.ends_in_contact and bi.contact_onset is not None
    # the contact is seen around when the simulator's contacts say the peg reached the socket
    touch = int(np.flatnonzero(result.rewards >= 3)[0])
    assert abs(bi.contact_onset - touch) < 40, (bi.contact_onset, touch)
