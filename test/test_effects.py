"""Observable effects of learned skills (svip.skills.effects): what `svip segment` writes, the
file's errors, and the verdict on scenes from recorded demonstrations and from the real cell
with the peg put where it touches the socket from outside."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest
from recorded_demos import record_demos, segmented_skills

from svip.bags import read_episode
from svip.cell.reward import contact_pairs
from svip.execution.held import WatchedAccount
from svip.planning.scene import PerceivedObject, PlanningScene
from svip.scene_graph.builder import SceneGraphBuilder
from svip.scene_graph.episodes import observations_from_episode
from svip.scene_graph.held_account import HeldAccount
from svip.scene_graph.observation import Observation
from svip.scene_graph.poses import compose, make_pose, yaw_of, yaw_quat
from svip.skills.effects import (
    HELD,
    EffectSettings,
    EffectWatch,
    SkillEffect,
    load_effect_settings,
    load_effects,
    relative_frame,
)
from svip.skills.subgoals import known_entities, parse_subgoal

pytestmark = pytest.mark.slow

ENTITIES = known_entities(["left", "right"], ["table"], ["peg", "socket"])


@pytest.fixture(scope="module")
def skills(tmp_path_factory):
    return segmented_skills(tmp_path_factory.getbasetemp(), 2)


@pytest.fixture(scope="module")
def effect(skills) -> SkillEffect:
    return SkillEffect.load(skills / "effect.json")


@pytest.fixture(scope="module")
def bag_observations(tmp_path_factory):
    bag = record_demos(tmp_path_factory.getbasetemp(), 2) / "episode_0000"
    episode = read_episode(bag)
    return episode, observations_from_episode(episode)


@pytest.fixture(scope="module")
def bag_account(bag_observations):
    """Each frame's scene graph and the held account's poses, as the monitor keeps them."""
    _, observations = bag_observations
    builder = SceneGraphBuilder()
    account = HeldAccount(load_effect_settings().held_account, builder.config.grasp.open_off)
    graphs, held = [], []
    for obs in observations:
        graphs.append(builder.update(obs))
        held.append(account.update(obs, graphs[-1]))
    return graphs, held


def scene_of(obs: Observation) -> PlanningScene:
    """The PlanningScene perception gave at a recorded frame with clouds."""
    objects = {
        name: PerceivedObject(
            name,
            obs.object_clouds[name],
            obs.object_centres[name],
            obs.object_yaw[name],
            obs.object_half_extents[name],
        )
        for name in ("peg", "socket")
    }
    return PlanningScene(obs.joint_positions, objects, obs.time)


def cloud_frames(observations: list[Observation]) -> list[int]:
    return [
        k
        for k, o in enumerate(observations)
        if all(
            n in o.object_clouds and o.object_centres.get(n) is not None for n in ("peg", "socket")
        )
    ]


# -- the file ---------------------------------------------------------------------------------
def test_segment_writes_the_insertions_effect_and_it_round_trips(skills, effect, tmp_path):
    assert (effect.skill, effect.child, effect.frame) == ("insert", "peg", "socket")
    # both objects held at the skill's start: read from the held account, between the full
    # boxes' centres (the 12 cm peg's centre 10 cm from the socket's: 2 cm of it in the tube)
    assert effect.poses == HELD
    assert effect.expected[0] == pytest.approx(0.10, abs=0.005)
    assert effect.contact_added == (("peg", "socket"),) and effect.contact_removed == ()
    assert (
        effect.demonstrations == 2 and effect.frames == 2 * load_effect_settings().frames_per_demo
    )
    # the tolerance is the demonstrations' spread plus the floor; the deep side of `along` more
    settings = load_effect_settings()
    assert all(t >= f for t, f in zip(effect.above, settings.floor, strict=True))
    assert effect.below[0] == pytest.approx(effect.above[0] + settings.deeper_m)
    copy = effect.save(tmp_path / "effect.json")
    assert SkillEffect.load(copy) == effect
    assert copy.read_bytes() == (skills / "effect.json").read_bytes()
    assert load_effects([skills]) == {"insert": effect}


def test_bad_effect_files_name_the_file_and_the_key(skills, tmp_path):
    with pytest.raises(ValueError, match="svip segment"):
        load_effects([tmp_path])
    path = tmp_path / "effect.json"
    path.write_text("{not json")
    with pytest.raises(ValueError, match=f"{path}: not valid JSON"):
        SkillEffect.load(path)
    good = json.loads((skills / "effect.json").read_text())
    path.write_text(json.dumps({**good, "format": "other/1"}))
    with pytest.raises(ValueError, match="format 'other/1'"):
        SkillEffect.load(path)
    broken = json.loads(json.dumps(good))
    del broken["effects"][0]["relative_pose"]["below"]
    path.write_text(json.dumps(broken))
    with pytest.raises(ValueError, match=r"effects\[0\]: missing key 'below' \(in relative_pose"):
        SkillEffect.load(path)
    broken = json.loads(json.dumps(good))
    broken["effects"][0]["relative_pose"]["above"]["along_m"] = -0.01
    path.write_text(json.dumps(broken))
    with pytest.raises(ValueError, match="every tolerance must be > 0"):
        SkillEffect.load(path)
    path.write_text(json.dumps({**good, "effects": good["effects"] * 2}))
    with pytest.raises(ValueError, match="skill 'insert' given twice"):
        load_effects([tmp_path])
    with pytest.raises(ValueError, match="no effect of skill 'fly'"):
        SkillEffect.load(skills / "effect.json", "fly")
    floor = {"along_m": 0.005, "across_m": 0.005, "up_m": 0.005, "yaw_deg": 5}
    with pytest.raises(ValueError, match=r"effects\.yaml: missing key 'deeper_m'"):
        EffectSettings.from_dict(
            {"frames_per_demo": 5, "std_multiple": 3, "watch_frames": 3, "floor": floor}
        )


def test_the_shipped_effect_is_read_from_all_fifty_demonstrations():
    from svip.skills.registry import find_skills

    shipped = load_effects([find_skills().get("insert").path])["insert"]
    assert shipped.demonstrations == 50 and shipped.contact_added == (("peg", "socket"),)


# -- the relative pose --------------------------------------------------------------------------
def test_the_boxes_half_turn_changes_no_component():
    rng = np.random.default_rng(0)
    for _ in range(200):
        child, frame = rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.3, 0.3, 3)
        cy, fy = rng.uniform(-math.pi, math.pi, 2)
        base = relative_frame(child, cy, frame, fy)
        for dc, df in ((math.pi, 0.0), (0.0, math.pi), (math.pi, -math.pi)):
            assert np.allclose(relative_frame(child, cy + dc, frame, fy + df), base, atol=1e-9)
        assert -math.pi / 2 < base[3] <= math.pi / 2 and base[0] >= 0


# -- recorded demonstrations ------------------------------------------------------------------
def test_holds_at_the_end_of_a_recorded_demonstration_not_at_its_start(
    effect, bag_observations, bag_account
):
    episode, observations = bag_observations
    _, held = bag_account
    frames = cloud_frames(observations)
    start, end = scene_of(observations[frames[0]]), scene_of(observations[frames[-1]])
    assert effect.check(end, held[frames[-1]]) == (True, "peg in socket's frame within tolerance")
    ok, why = effect.check(start, held[frames[0]])
    assert not ok and why == "no Contact(peg, socket)"
    # without the account (perception alone) a held effect is not judged
    ok, why = effect.check(end)
    assert not ok and why == "peg, socket not held by the robot's account"
    # the peg on its way in, not at the pin yet: the last frame with clouds before reward 4
    k4 = int(np.argmax(episode.reward >= 4))
    before = [k for k in frames if k < k4][-1]
    ok, why = effect.check(scene_of(observations[before]), held[before])
    assert not ok, why


def test_the_watch_on_the_monitors_graphs_comes_after_the_peg_is_in(
    effect, bag_observations, bag_account
):
    episode, observations = bag_observations
    graphs, held = bag_account
    watch = EffectWatch(effect, load_effect_settings().watch_frames)
    first = None
    for k, obs in enumerate(observations):
        fresh = all(obs.object_centres.get(n) is not None for n in effect.objects)
        if fresh and watch.update(graphs[k], held[k]) and first is None:
            first = k
    k4 = int(np.argmax(episode.reward >= 4))
    assert watch.observed and first is not None
    assert k4 <= first <= k4 + 20, (k4, first)


def test_one_lucky_frame_is_not_an_observed_effect(effect, bag_observations, bag_account):
    _, observations = bag_observations
    _, held = bag_account
    frames = cloud_frames(observations)
    done = (scene_of(observations[frames[-1]]), held[frames[-1]])
    not_done = (scene_of(observations[frames[0]]), held[frames[0]])
    watch = EffectWatch(effect, 3)
    seen = [watch.update(*s) for s in (done, done, not_done, done, done, done, not_done)]
    assert seen == [False, False, False, False, False, True, False]
    assert watch.why == "no Contact(peg, socket)"
    # a frame that misses the peg and whose account lacks it neither counts nor resets
    scene = done[0]
    missed = (PlanningScene(scene.q, {"socket": scene.objects["socket"]}, scene.stamp), {})
    seen = [watch.update(*s) for s in (done, done, missed, done)]
    assert seen == [False, False, False, True] and watch.streak == 3
    with pytest.raises(ValueError, match="frames must be >= 1"):
        EffectWatch(effect, 0)


# -- the real cell, the peg put where it touches the socket from outside ------------------------
@pytest.fixture(scope="module")
def inserted_cell():
    from svip.cell.bridge import CellBridge
    from svip.commands.eval_skill import reach_g_pre
    from svip.demos.scripted import scripted_actions
    from svip.execution.cell import InProcessCell

    bridge = CellBridge(setup="id", seed=0)
    bridge.reset("id", 0)
    cell = InProcessCell(bridge)
    account = WatchedAccount(load_effect_settings().held_account)
    steps = len(scripted_actions(bridge.setup, bridge.cell.start_command)) - 1
    reach_g_pre(bridge, steps, lambda: account(cell.observe()[0]), cell.camera_period_steps)
    assert bridge.cell.reward() == 4  # the referee: the scripted insertion is done
    yield bridge, cell, account
    bridge.close()


# Peg poses in the socket's body frame (x along the tube, open at both ends; walls at +-0.02 m,
# 0.002 thick, 0.06 long; the peg a 0.12 x 0.02 x 0.02 m box), each pressed 0.2 mm into a wall.
OUTSIDE = {
    "beside, along the outer wall": ((0.05, 0.0318, 0.0), 0.0),
    "beside, centred": ((0.0, -0.0318, 0.0), 0.0),
    "tip on the side wall, crosswise": ((0.0, 0.0818, 0.0), math.pi / 2),
    "tip on the tube's rim": ((0.1198, 0.02, 0.0), 0.0),
    "lying on the socket": ((0.07, 0.0, 0.0318), 0.0),
}


def test_a_peg_touching_the_socket_from_outside_is_not_a_done_insertion(effect, inserted_cell):
    """The peg where it touches the socket from outside, perceived there (its cloud touches the
    socket's) and held there by the account (a grasp that puts it there)."""
    bridge, cell, account = inserted_cell
    env = bridge.cell
    scene, held = account(cell.observe()[0])
    ok, why = effect.check(scene, held)
    assert ok, why
    peg = env._object_qpos_adr("peg")
    socket = env.object_state("socket")
    socket_pose = make_pose(socket.position, socket.quaternion)
    peg_geom, socket_geoms = env.object_geom_ids("peg"), set(env.object_geom_ids("socket"))
    saved = env.data.qpos.copy()
    try:
        for what, (position, yaw) in OUTSIDE.items():
            world = compose(socket_pose, make_pose(np.array(position), yaw_quat(yaw)))
            env.data.qpos[peg : peg + 7] = world
            mujoco.mj_forward(env.model, env.data)
            pairs = contact_pairs(env.data)
            touching = any(frozenset((p, s)) in pairs for p in peg_geom for s in socket_geoms)
            assert touching, f"{what}: the simulator sees no peg-socket contact"
            held = {"socket": socket_pose, "peg": world}
            ok, why = effect.check(cell.observe()[0], held)
            assert not ok, f"{what}: the effect holds"
            assert "peg in socket's frame" in why or "no Contact" in why, why
    finally:
        env.data.qpos[:] = saved
        mujoco.mj_forward(env.model, env.data)


# -- sub-goals --------------------------------------------------------------------------------
def test_done_biop_is_a_sub_goal_where_the_skill_has_an_effect(bag_observations):
    _, observations = bag_observations
    graph = SceneGraphBuilder().update(observations[0])
    alone = parse_subgoal("(DoneBiOp insert)", ENTITIES, {"insert"})
    both = parse_subgoal("(and (DoneBiOp insert) (AtPose peg))", ENTITIES, {"insert"})
    assert alone.holds(graph, observed=frozenset({"insert"}))
    assert not alone.holds(graph)
    assert both.holds(graph, observed=frozenset({"insert"}))
    assert not parse_subgoal(
        "(and (DoneBiOp insert) (AtGrasp right peg))", ENTITIES, {"insert"}
    ).holds(graph, observed=frozenset({"insert"}))
    for text, error in (
        ("(DoneBiOp fly)", "no effect of skill 'fly' is known (known: insert)"),
        ("(DoneBiOp)", "DoneBiOp takes 1 argument"),
    ):
        with pytest.raises(ValueError, match=error.replace("(", r"\(").replace(")", r"\)")):
            parse_subgoal(text, ENTITIES, {"insert"})


def test_a_held_peg_passing_through_the_tolerance_is_not_done_until_it_stands_still(
    effect, bag_observations, bag_account
):
    _, observations = bag_observations
    _, held = bag_account
    k = cloud_frames(observations)[-1]
    scene, end = scene_of(observations[k]), held[k]
    watch = EffectWatch(effect, 2, load_effect_settings().still_m)

    def at(offset: float) -> dict[str, np.ndarray]:
        """The held account's poses with the peg `offset` along the socket's frame."""
        peg, yaw = end["peg"].copy(), yaw_of(end["socket"][3:])
        socket_x = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        sign = 1.0 if float(np.dot(peg[:3] - end["socket"][:3], socket_x)) >= 0 else -1.0
        peg[:3] += sign * offset * socket_x
        return {"socket": end["socket"], "peg": peg}

    # coming in 9 mm a frame, both frames within the tolerance: not done
    coming = [watch.update(scene, at(d)) for d in (0.003, -0.006)]
    assert coming == [False, False] and "still moving" in watch.why, watch.why
    assert effect.check(scene, at(0.003))[0] and effect.check(scene, at(-0.006))[0]
    # stopped there (or the fingers sliding on, 2 mm a frame): done after two such frames
    assert [watch.update(scene, at(-0.006 - d)) for d in (0.0, 0.002)] == [False, True]
    with pytest.raises(ValueError, match="still_m must be >= 0"):
        EffectWatch(effect, 2, -1.0)


def test_a_held_peg_stopped_short_of_the_pin_is_not_done_within_the_effects_tolerance():
    """A peg the held account reads stopped a few millimetres shallower than the
    demonstrations ended (a learned insertion jammed in the tube and crept to a stop) passes
    the effect's own tolerance but not the watch's shallower_m; at the demonstrations' depth, or
    deeper (the fingers slid at the pin), it is done."""
    from svip.scene_graph.graph import CONTACT, Edge, GraphNode, SceneGraph
    from svip.skills.registry import find_skills

    effect = load_effects([find_skills().get("insert").path])["insert"]
    settings = load_effect_settings()
    assert effect.poses == HELD and 0 < settings.shallower_m < effect.above[0]
    graph = SceneGraph(
        (GraphNode("peg", "object"), GraphNode("socket", "object")),
        (Edge("peg", "socket", CONTACT),),
    )
    yaw = 0.4
    socket = make_pose(np.array([0.05, 0.45, 0.2]), yaw_quat(yaw))
    axis = np.array([math.cos(yaw), math.sin(yaw), 0.0])

    def held(along: float) -> dict[str, np.ndarray]:
        peg = make_pose(socket[:3] + along * axis, yaw_quat(yaw + math.pi))
        return {"socket": socket, "peg": peg}

    def watched(along: float, shallower_m: float, frames: int = 8) -> EffectWatch:
        watch = EffectWatch(effect, settings.watch_frames, settings.still_m, shallower_m)
        for _ in range(frames):  # standing still there
            watch.update(graph, held(along))
        return watch

    expected = effect.expected[0]
    short = expected + 2.0 * settings.shallower_m  # 6 mm shallower: inside the effect's 9.6
    assert effect.check(graph, held(short))[0]
    watch = watched(short, settings.shallower_m)
    assert not watch.observed and "shallower than the demonstrations ended" in watch.why
    assert watched(short, 0.0).observed  # the effect's tolerance alone takes it
    assert watched(expected + 0.5 * settings.shallower_m, settings.shallower_m).observed
    assert watched(expected - 0.02, settings.shallower_m).observed  # slid 2 cm at the pin
    # the watch still needs its frames: one fewer than watch_frames + 1 (the first has no
    # frame before it to be still against) is not enough
    assert not watched(expected, settings.shallower_m, settings.watch_frames).observed
    with pytest.raises(ValueError, match="shallower_m must be >= 0"):
        EffectWatch(effect, 2, 0.008, -0.001)
    from svip.config import load_yaml

    raw = dict(load_yaml("effects.yaml"), shallower_m=-0.001)
    with pytest.raises(ValueError, match="shallower_m must be >= 0"):
        EffectSettings.from_dict(raw)
