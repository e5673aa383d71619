"""Scene graphs from perception: nodes and edges, predicates, hysteresis, Pr(G)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from svip.scene_graph import (
    AT_CONF,
    AT_GRASP,
    AT_POSE,
    AT_RELATIVE_POSE,
    CONTACT,
    Edge,
    GraphNode,
    Latch,
    Observation,
    Region,
    SceneGraph,
    SceneGraphBuilder,
    build_sequence,
    load_scene_graph_config,
)
from svip.scene_graph.poses import compose, object_pose, relative_pose
from svip.skills import Pr

CFG = load_scene_graph_config()
PEG = np.array([0.15, 0.5, 0.01])
SOCKET = np.array([-0.15, 0.5, 0.022])
HALF = {"peg": np.array([0.06, 0.01, 0.01]), "socket": np.array([0.06, 0.022, 0.022])}
FAR = {"left": np.array([-0.3, 0.5, 0.3]), "right": np.array([0.3, 0.5, 0.3])}


def box_cloud(centre: np.ndarray, half: np.ndarray, step: float = 0.004) -> np.ndarray:
    xs = np.arange(-half[0], half[0] + 1e-9, step)
    ys = np.arange(-half[1], half[1] + 1e-9, step)
    zs = np.arange(-half[2], half[2] + 1e-9, step)
    top = [[x, y, half[2]] for x in xs for y in ys]
    sides = [[x, s * half[1], z] for x in xs for z in zs for s in (-1, 1)]
    return centre + np.array(top + sides)


def observe(
    t: float, *, peg=PEG, socket=SOCKET, grippers=None, openings=None, with_clouds=True
) -> Observation:
    grippers = {**FAR, **(grippers or {})}
    openings = {"left": 1.0, "right": 1.0, **(openings or {})}
    centres = {"peg": peg, "socket": socket}
    return Observation(
        time=t,
        object_centres=centres,
        gripper_centres=grippers,
        gripper_openings=openings,
        joint_positions=np.linspace(-1, 1, 14),
        object_clouds={n: box_cloud(c, HALF[n]) for n, c in centres.items()} if with_clouds else {},
        object_yaw={"peg": 0.0, "socket": 0.0},
        object_half_extents=dict(HALF),
    )


def run(observations: list[Observation], config=CFG):
    return build_sequence(observations, SceneGraphBuilder(config))


def kinds(graph: SceneGraph) -> set[tuple[str, str, str]]:
    return {k for k in graph.structure() if k[2] != AT_CONF}


# -- graph data structures ------------------------------------------------------------------------
def make_graph(pose_x: float, with_contact: bool = False) -> SceneGraph:
    nodes = (
        GraphNode("table", "region"),
        GraphNode("left", "gripper"),
        GraphNode("peg", "object"),
        GraphNode("socket", "object"),
    )
    edges = [
        Edge("table", "left", AT_CONF, configuration=np.zeros(6)),
        Edge("table", "peg", AT_POSE, pose=object_pose(np.array([pose_x, 0.5, 0.01]), 0.0)),
        Edge("left", "socket", AT_GRASP, pose=object_pose(np.zeros(3), 0.0)),
    ]
    if with_contact:
        edges.append(Edge("peg", "socket", CONTACT))
    return SceneGraph(nodes, tuple(edges), stamp=1.0)


def test_structure_is_the_discrete_part():
    a, b = make_graph(0.10), make_graph(0.25)
    assert a.same_mode(b) and a.structure() == b.structure()
    assert not a.same_mode(make_graph(0.10, with_contact=True))
    assert a.structure() == {
        ("table", "left", AT_CONF),
        ("table", "peg", AT_POSE),
        ("left", "socket", AT_GRASP),
    }
    assert a.held_by("left") == "socket"


def test_graph_rejects_bad_edges_and_nodes():
    nodes = (GraphNode("table", "region"), GraphNode("peg", "object"))
    with pytest.raises(ValueError, match="no node named 'left'"):
        SceneGraph(nodes, (Edge("left", "peg", AT_GRASP),))
    with pytest.raises(ValueError, match="is a object, not a gripper"):
        SceneGraph(nodes, (Edge("peg", "peg", AT_GRASP),))
    with pytest.raises(ValueError, match="unknown edge predicate"):
        Edge("table", "peg", "Holding")
    with pytest.raises(ValueError, match="unknown kind"):
        GraphNode("x", "robot")
    with pytest.raises(ValueError, match="7 finite numbers"):
        Edge("table", "peg", AT_POSE, pose=np.zeros(3))


def test_observation_rejects_bad_input():
    with pytest.raises(ValueError, match="expected 14"):
        replace(observe(0.0), joint_positions=np.zeros(12))
    with pytest.raises(ValueError, match="NaN"):
        replace(observe(0.0), joint_positions=np.full(14, np.nan))
    with pytest.raises(ValueError, match="partly NaN"):
        replace(observe(0.0), object_centres={"peg": np.array([0.1, np.nan, 0.0])})
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        replace(observe(0.0), object_clouds={"peg": np.zeros((5, 2))})
    seen = replace(observe(0.0), object_centres={"peg": np.full(3, np.nan), "socket": SOCKET})
    assert seen.object_centres["peg"] is None  # all-NaN = not seen


def test_observations_out_of_order_are_an_error():
    with pytest.raises(ValueError, match="observation 1"):
        run([observe(0.1), observe(0.1)])


# -- predicates -----------------------------------------------------------------------------------
def test_objects_on_the_table_rest_and_grippers_have_confs():
    graph = run([observe(0.0)]).frames[0]
    assert kinds(graph) == {("table", "peg", AT_POSE), ("table", "socket", AT_POSE)}
    confs = graph.edges_of(AT_CONF)
    assert [e.child for e in confs] == ["left", "right"]
    assert np.allclose(confs[0].configuration, np.linspace(-1, 1, 14)[:6])
    assert np.allclose(confs[1].configuration, np.linspace(-1, 1, 14)[7:13])
    peg = graph.edge("table", "peg", AT_POSE)
    assert np.allclose(peg.pose[:3], PEG)


def test_grasp_needs_a_closed_gripper_at_the_object():
    at_peg = {"right": PEG + np.array([0.0, 0.0, 0.005])}
    frames = [observe(0.02 * i, grippers=at_peg, openings={"right": 1.0}) for i in range(5)]
    frames += [observe(0.1 + 0.02 * i, grippers=at_peg, openings={"right": 0.35}) for i in range(6)]
    seq = run(frames)
    assert seq.frames[4].held_by("right") is None  # open at the object: no grasp
    last = seq.frames[-1]
    assert last.held_by("right") == "peg"
    # grasped: no longer resting on the table, and g is the gripper in the peg's frame
    assert ("table", "peg", AT_POSE) not in last.structure()
    g = last.edge("right", "peg", AT_GRASP).pose
    assert np.allclose(g[:3], [0.0, 0.0, 0.005], atol=1e-9)
    # closed far from every object: nothing grasped
    far = run([observe(0.02 * i, openings={"left": 0.0}) for i in range(6)])
    assert far.frames[-1].held_by("left") is None
    # closed at the object past every object's width (grasp.empty_below): the fingers met on
    # nothing, the peg slipped out or was never between them; the grasp ends
    frames += [observe(0.3 + 0.02 * i, grippers=at_peg, openings={"right": 0.1}) for i in range(6)]
    assert run(frames).frames[-1].held_by("right") is None


def test_lifted_and_released_objects():
    lift = PEG + np.array([0.0, 0.0, 0.1])
    frames = [observe(0.02 * i, peg=lift, with_clouds=False) for i in range(6)]
    graph = run(frames).frames[-1]
    assert ("table", "peg", AT_POSE) not in graph.structure()  # in the air, not grasped


def test_object_on_a_pad_rests_on_the_region():
    pad = Region("pad1", x=0.15, y=0.5, z=0.0, half_x=0.08, half_y=0.08)
    bin_ = Region("bin", x=-0.15, y=0.5, z=0.0, half_x=0.08, half_y=0.08, container=True)
    graph = run([observe(0.0)], CFG.with_regions((pad, bin_))).frames[0]
    assert kinds(graph) == {("pad1", "peg", AT_RELATIVE_POSE), ("bin", "socket", AT_RELATIVE_POSE)}
    rel = graph.edge("pad1", "peg", AT_RELATIVE_POSE).pose
    assert np.allclose(rel[:3], PEG - pad.centre)
    atoms = Pr(graph, containers=frozenset({"bin"}))
    assert ("On", "peg", "pad1") in atoms and ("In", "bin", "socket") in atoms
    assert ("On", "socket", "bin") in atoms


def test_contact_between_objects():
    peg = SOCKET + np.array([0.12, 0.0, -0.01])  # peg end against the socket end
    graph = run([observe(0.0, peg=peg)]).frames[0]
    assert ("peg", "socket", CONTACT) in graph.structure()
    apart = run([observe(0.0)]).frames[0]
    assert not apart.edges_of(CONTACT)
    rel = graph.edge("peg", "socket", CONTACT).pose
    assert np.allclose(compose(object_pose(peg, 0.0), rel)[:3], SOCKET)


def test_relative_pose_round_trip():
    parent = object_pose(np.array([0.1, 0.2, 0.3]), 0.7)
    child = object_pose(np.array([-0.2, 0.4, 0.0]), -1.1)
    assert np.allclose(compose(parent, relative_pose(parent, child)), child)


def test_pr_of_a_graph():
    atoms = Pr(make_graph(0.1, with_contact=True))
    assert atoms == {
        ("AtConf", "left", "q_left"),
        ("AtPose", "peg", "p_peg"),
        ("On", "peg", "table"),
        ("AtGrasp", "left", "socket", "g_left_socket"),
        ("Contact", "peg", "socket"),
    }


# -- hysteresis -----------------------------------------------------------------------------------
def test_latch_needs_dwell_consecutive_frames():
    latch = Latch(dwell=3)
    assert [latch.update(r) for r in (True, True, None, True, True, True, False)] == [
        False,
        False,
        False,
        False,
        False,
        True,
        True,
    ]
    assert Latch(1).update(True) is True
    with pytest.raises(ValueError):
        Latch(0)


def noisy_grasp_frames(rng: np.random.Generator, centre: float, spread: float, n: int = 300):
    """The right gripper at the peg, its opening noisy around `centre`."""
    at_peg = {"right": PEG + np.array([0.0, 0.0, 0.005])}
    return [
        observe(
            0.02 * i, grippers=at_peg, openings={"right": float(centre + rng.normal(0.0, spread))}
        )
        for i in range(n)
    ]


def grasp_events(seq) -> int:
    return sum(
        1
        for a, b in zip(seq.frames, seq.frames[1:], strict=False)
        if (a.held_by("right") is None) != (b.held_by("right") is None)
    )


def test_noisy_opening_around_a_threshold_makes_no_spurious_events():
    rng = np.random.default_rng(0)
    th = CFG.grasp
    middle = (th.close_on + th.open_off) / 2
    spread = (th.open_off - th.close_on) / 5
    seq = run(noisy_grasp_frames(rng, middle, spread))
    assert grasp_events(seq) == 0
    # the same signal through a latch with no band and no dwell chatters
    naive = replace(CFG, dwell_frames=1, grasp=replace(th, close_on=middle, open_off=middle + 1e-6))
    assert (
        grasp_events(run(noisy_grasp_frames(np.random.default_rng(0), middle, spread), naive)) > 20
    )


def test_noisy_opening_across_the_on_threshold_gives_one_grasp():
    rng = np.random.default_rng(1)
    th = CFG.grasp
    frames = noisy_grasp_frames(rng, 1.0, 0.02, n=40)
    frames += [
        replace(f, time=f.time + 0.8) for f in noisy_grasp_frames(rng, th.close_on, 0.03, n=200)
    ]
    assert grasp_events(run(frames)) == 1


def test_noisy_distance_around_the_grasp_threshold_makes_no_spurious_events():
    rng = np.random.default_rng(2)
    th = CFG.grasp
    gap = (th.distance_on_m + th.distance_off_m) / 2
    frames = []
    for i in range(300):
        dz = gap + HALF["peg"][2] + rng.normal(0.0, (th.distance_off_m - th.distance_on_m) / 6)
        frames.append(
            observe(
                0.02 * i, grippers={"right": PEG + np.array([0, 0, dz])}, openings={"right": 0.35}
            )
        )
    seq = run(frames)
    assert grasp_events(seq) == 0
    assert len(seq.events) == 1


def test_lost_frames_hold_the_state():
    at_peg = {"right": PEG + np.array([0.0, 0.0, 0.005])}
    frames = [observe(0.02 * i, grippers=at_peg, openings={"right": 0.35}) for i in range(6)]
    blind = Observation(
        time=0.2,
        object_centres={"peg": None, "socket": None},
        gripper_centres={"left": None, "right": None},
        gripper_openings={"left": None, "right": None},
        joint_positions=np.zeros(14),
    )
    seq = run([*frames, blind])
    assert seq.frames[-1].held_by("right") == "peg"
    assert seq.frames[-1].structure() == seq.frames[-2].structure()


def test_graph_satisfies_for_a_sub_goal_monitor():
    from svip.skills import graph_satisfies
    from svip.strips.task import lit, neg

    g = make_graph(0.1)
    assert graph_satisfies(g, [("AtGrasp", "left", "socket", "?g"), ("On", "peg", "table")])
    assert not graph_satisfies(g, [("AtGrasp", "left", "peg", "?g")])
    assert not graph_satisfies(g, [lit("HandEmpty", "left")])  # left holds the socket
    assert graph_satisfies(g, [neg("Contact", "peg", "socket")])
    assert not graph_satisfies(
        make_graph(0.1, with_contact=True), [neg("Contact", "peg", "socket")]
    )


def test_sequence_description():
    at_peg = {"right": PEG + np.array([0.0, 0.0, 0.005])}
    frames = [
        observe(0.02 * i, grippers=at_peg, openings={"right": 1.0 if i < 3 else 0.35})
        for i in range(8)
    ]
    text = run(frames).describe()
    assert text.splitlines()[0].startswith("G0 frame 0 t=0.00s: AtPose(table, peg)")
    assert "AtGrasp(right, peg)" in text.splitlines()[1]
