"""The held account from a stream of observations and graphs (svip.scene_graph.held_account):
the grasp is fixed from the object's resting views clear of the grippers, the object then
moves rigidly with its gripper however badly it is seen, and an object seen fallen below it
ends the account until the next grasp."""

from __future__ import annotations

import math

import numpy as np
import pytest

from svip.scene_graph.builder import SceneGraphBuilder
from svip.scene_graph.graph import AT_GRASP, AT_POSE, Edge, GraphNode, SceneGraph
from svip.scene_graph.held_account import HeldAccount, HeldAccountSettings, held_graph
from svip.scene_graph.observation import Observation
from svip.scene_graph.poses import make_pose, quat_mul, yaw_of, yaw_quat

HALF = np.array([0.06, 0.01, 0.01])  # a peg lying on the table
REST = np.array([0.1, 0.5, 0.01])
DOWN = np.array([0.0, 1.0, 0.0, 0.0])  # a gripper pointing down (w-first)
AXIS = np.array([math.cos(0.3), math.sin(0.3), 0.0])  # the peg's, lying at yaw 0.3
GRIP = quat_mul(yaw_quat(0.3), DOWN)  # pointing down, its fingers closing across the peg


def top_face(centre, yaw: float, half=HALF) -> np.ndarray:
    """A box's top face as a camera above sees it."""
    xs, ys = np.meshgrid(np.linspace(-half[0], half[0], 13), np.linspace(-half[1], half[1], 5))
    c, s = math.cos(yaw), math.sin(yaw)
    x = c * xs.ravel() - s * ys.ravel() + centre[0]
    y = s * xs.ravel() + c * ys.ravel() + centre[1]
    return np.column_stack([x, y, np.full(x.size, centre[2] + half[2])])


class Stream:
    """Observations and graphs in time order: one peg and the left gripper."""

    def __init__(self, empty_opening: float = 0.0) -> None:
        self.account = HeldAccount(
            HeldAccountSettings(clear_m=0.10, rest_frames=5, agreement_m=0.05),
            empty_opening=empty_opening,
        )
        self.t = 0.0

    def step(self, gripper, seen=None, yaw=0.3, held=False, resting=True, cloud=None, opening=0.3):
        """`seen`: the peg's perceived centre (its cloud: `cloud`, else the top face of that
        box), or None (hidden); `held`: the graph's AtGrasp(left, peg); `opening`: the left
        gripper's (0 closed, 1 open)."""
        self.t += 0.1
        centres, clouds, yaws, halves = {}, {}, {}, {}
        if seen is not None:
            centres["peg"], yaws["peg"], halves["peg"] = np.asarray(seen, float), yaw, HALF
            clouds["peg"] = top_face(seen, yaw) if cloud is None else cloud
        obs = Observation(
            time=self.t,
            object_centres=centres,
            gripper_centres={"left": gripper[:3]},
            gripper_openings={"left": opening},
            joint_positions=np.zeros(14),
            object_clouds=clouds,
            object_yaw=yaws,
            object_half_extents=halves,
            gripper_quats={"left": gripper[3:]},
        )
        edges = []
        if held:
            edges.append(Edge("left", "peg", AT_GRASP, pose=make_pose(np.zeros(3))))
        elif resting:
            edges.append(Edge("table", "peg", AT_POSE, pose=make_pose(REST)))
        nodes = (GraphNode("table", "region"), GraphNode("left", "gripper"))
        nodes += (GraphNode("peg", "object"),)
        return self.account.update(obs, SceneGraph(nodes, tuple(edges), stamp=self.t))


def picked(stream: Stream):
    """The peg seen resting (gripper far, then close), grasped 2 cm off its centre."""
    far = make_pose(REST + np.array([0.0, 0.0, 0.3]), DOWN)
    for k in range(6):  # resting, clear of the gripper: the median of the last 5 fixes it
        assert stream.step(far, REST + np.array([0.001 * (k % 2), 0.0, 0.0])) == {}
    grasp = make_pose(REST + np.array([0.001, 0.0, 0.02]) + 0.02 * AXIS, GRIP)
    # the gripper closing over it hides half of it: a box fitted 3 cm off, not used for the grasp
    half = top_face(REST + 0.03 * AXIS, 0.3, np.array([0.03, 0.01, 0.01]))
    assert stream.step(grasp, REST + 0.03 * AXIS, cloud=half) == {}
    poses = stream.step(grasp, REST + 0.03 * AXIS, held=True, cloud=half)
    return grasp, poses


def test_a_held_object_moves_with_its_gripper_at_the_grasp_fixed_at_rest() -> None:
    stream = Stream()
    grasp, poses = picked(stream)
    assert np.allclose(poses["peg"][:3], REST + np.array([0.001, 0.0, 0.0]), atol=1e-9)
    assert yaw_of(poses["peg"][3:]) == pytest.approx(0.3)
    # lifted by 10 cm and turned by 0.5 rad about the vertical: the peg goes with it
    moved = make_pose(grasp[:3] + np.array([0.0, 0.0, 0.1]), quat_mul(yaw_quat(0.5), GRIP))
    poses = stream.step(moved, None, held=True)  # hidden by the fingers: still held
    lever = REST + np.array([0.001, 0.0, 0.0]) - grasp[:3]
    c, s = math.cos(0.5), math.sin(0.5)
    expected = moved[:3] + np.array(
        [c * lever[0] - s * lever[1], s * lever[0] + c * lever[1], lever[2]]
    )
    assert np.allclose(poses["peg"][:3], expected, atol=1e-9)
    assert yaw_of(poses["peg"][3:]) == pytest.approx(0.8)
    # a strip 8 mm wide of its top seen between the fingers, a box of its length fitted to it
    # 4 cm off along its axis and 40 deg turned: the account stands, where it was
    strip = top_face(poses["peg"][:3], 0.8, half=np.array([0.004, 0.01, 0.01]))
    box_off = poses["peg"][:3] + 0.04 * np.array([math.cos(0.8), math.sin(0.8), 0.0])
    again = stream.step(moved, box_off, yaw=0.8 + 0.7, held=True, cloud=strip)
    assert np.allclose(again["peg"], poses["peg"])
    # the AtGrasp edge off (perception's box strayed from the fingers) while the gripper stays
    # closed: the account stands; the gripper opening ends it
    assert np.allclose(stream.step(moved, None, resting=False)["peg"], poses["peg"])
    assert stream.step(moved, None, resting=False, opening=0.95) == {}
    assert stream.step(moved, None, held=True) == {}  # closed again: no resting view since


@pytest.mark.parametrize("off_deg", [15.0, -25.0, 50.0])
def test_the_grasp_takes_the_axis_and_centre_across_from_the_closed_fingers(off_deg) -> None:
    """The peg seen resting `off_deg` off square to the fingers that close on it and 5 mm aside
    of them (a box fitted to a mask that erred) is held as the closed fingers leave it: its
    axis square to their closing axis, its centre between them, along its axis and in height as
    seen (pinch_within_deg 30). 50 degrees off, the fingers did not close across it: as seen."""
    account = HeldAccount(HeldAccountSettings(pinch_within_deg=30.0))
    stream = Stream()
    stream.account = account
    yaw = 0.3 + math.radians(off_deg)
    across = np.array([-AXIS[1], AXIS[0], 0.0])
    seen = REST + 0.005 * across
    far = make_pose(REST + np.array([0.0, 0.0, 0.3]), DOWN)
    for _ in range(5):
        assert stream.step(far, seen, yaw=yaw) == {}
    grasp = make_pose(REST + np.array([0.0, 0.0, 0.02]) + 0.02 * AXIS, GRIP)
    poses = stream.step(grasp, None, held=True)
    if abs(off_deg) > 30:
        assert np.allclose(poses["peg"][:3], seen, atol=1e-9)
        assert yaw_of(poses["peg"][3:]) == pytest.approx(yaw)
        return
    assert np.allclose(poses["peg"][:3], REST, atol=1e-9)
    assert yaw_of(poses["peg"][3:]) == pytest.approx(0.3)


def test_fingers_closed_past_every_object_end_the_account() -> None:
    """Below empty_opening (scene_graph.yaml grasp.empty_below) the fingers met on nothing: a
    cube the taker never closed on, a peg that slipped out; the account of the grasp ends."""
    stream = Stream(empty_opening=0.2)
    grasp, poses = picked(stream)
    assert "peg" in poses
    assert "peg" in stream.step(grasp, None, resting=False, opening=0.25)  # on the peg still
    assert stream.step(grasp, None, resting=False, opening=0.1) == {}


def test_a_held_object_seen_fallen_ends_the_account_until_the_next_grasp() -> None:
    stream = Stream()
    grasp, _ = picked(stream)
    lifted = grasp.copy()
    lifted[2] += 0.10
    # along its axis, beside it, turned: perception of a held object cannot tell, the account
    # stands (a box 3 cm off along its axis, with its cloud)
    along = REST + np.array([0.001, 0.0, 0.1]) - 0.03 * AXIS
    assert "peg" in stream.step(lifted, along, held=True)
    # its points on the table, 10 cm below the gripper's grasp: it fell
    assert stream.step(lifted, REST, held=True) == {}
    assert stream.account.why["peg"] == "peg seen 8.0 cm below where the left grasp puts it"
    # still grasped: no account (its resting views are gone), not even where it should be
    assert stream.step(grasp, REST, held=True) == {}
    # let go and seen resting clear of the gripper again: the next grasp has an account
    far = make_pose(REST + np.array([0.0, 0.0, 0.3]), DOWN)
    assert stream.step(grasp, REST, opening=1.0) == {}
    for _ in range(3):
        assert stream.step(far, REST, opening=1.0) == {}
    assert "peg" not in stream.account.why
    assert "peg" in stream.step(grasp, REST, held=True)


def test_a_grasp_with_no_resting_view_clear_of_the_grippers_has_no_account() -> None:
    stream = Stream()
    near = make_pose(REST + np.array([0.0, 0.0, 0.05]), DOWN)
    assert stream.step(near, REST) == {}
    assert stream.step(near, REST, held=True) == {}
    assert "not seen resting clear of the grippers" in stream.account.why["peg"]


def test_bad_settings_name_the_key() -> None:
    with pytest.raises(ValueError, match="held_account: missing key 'rest_frames'"):
        HeldAccountSettings.from_dict({"clear_m": 0.1, "agreement_m": 0.05}, "effects.yaml")
    good = {"clear_m": 0.1, "rest_frames": 5, "agreement_m": 0.05, "pinch_within_deg": 30.0}
    with pytest.raises(ValueError, match="must be > 0"):
        HeldAccountSettings.from_dict({**good, "agreement_m": 0.0}, "effects.yaml")
    with pytest.raises(ValueError, match=r"pinch_within_deg must be in \[0, 90\)"):
        HeldAccountSettings.from_dict({**good, "pinch_within_deg": 90.0}, "effects.yaml")


def test_a_grasp_the_account_holds_stays_in_the_graph_when_the_box_strays() -> None:
    """As recorded through the graph on dev seed 7011 (replayed through the monitor's builder
    and account): the peg seen resting as the right gripper closed on it, then no frame during
    the 8 cm lift, then one whose peg was perception's stand-in where it had rested (the lifted
    peg seen badly, its last good measurement on the table; the frame's cloud came with a later
    joint state). The builder read the gripper 7 cm from the box, dropped AtGrasp after its
    dwell and stood the peg on the table; the monitor then reported "(AtGrasp right peg) does
    not hold" until its deadline. The robot's own account (taken, the fingers closed on
    something since) holds it: held_graph keeps the grasp, until the gripper opens."""
    builder = SceneGraphBuilder()
    account = HeldAccount(HeldAccountSettings(), release_opening=0.93, empty_opening=0.2)
    rest = np.array([0.114, 0.488, 0.012])
    t = [0.0]

    def step(right, opening, peg=None, cloud=True):
        """`peg`: its box's centre in /perception/objects; `cloud`: whether the observation
        has its points from /perception/points (the top face of that box)."""
        t[0] += 0.02
        seen = {} if peg is None else {"peg": np.asarray(peg, float)}
        obs = Observation(
            time=t[0],
            object_centres=seen,
            gripper_centres={"left": np.array([-0.2, 0.5, 0.3]), "right": np.asarray(right)},
            gripper_openings={"left": 1.0, "right": opening},
            joint_positions=np.zeros(14),
            object_clouds={n: top_face(c, 0.0) for n, c in seen.items() if cloud},
            object_yaw=dict.fromkeys(seen, 0.0),
            object_half_extents={n: HALF + np.array([0, 0, 0.002]) for n in seen},
            gripper_quats={"left": DOWN, "right": DOWN},
        )
        graph = builder.update(obs)
        account.update(obs, graph)
        return graph, held_graph(graph, account.grasps())

    def labels(graph) -> set[str]:
        return {e.label for e in graph.edges if e.predicate != "AtConf"}

    for k in range(30):  # resting, the gripper 30 cm above it: a frame every 5 joint states
        step([0.137, 0.488, 0.3], 1.0, rest if k % 5 == 0 else None)
    for k in range(20):  # down onto it and closed: the fingers stop on the peg at 0.32
        z = max(0.3 - 0.03 * k, 0.019)
        step([0.137, 0.488, z], 1.0 if z > 0.019 else 0.32, rest if k % 5 == 0 else None)
    graph, kept = step([0.137, 0.488, 0.019], 0.32, rest)
    assert "AtGrasp(right, peg)" in labels(graph)
    for k in range(24):  # lifted 8 cm: no frame perceived on the way
        graph, kept = step([0.137, 0.488, 0.019 + 0.08 * (k + 1) / 24], 0.317)
    graph, kept = step([0.137, 0.488, 0.099], 0.317, rest, cloud=False)  # the stand-in
    for _ in range(3):
        graph, kept = step([0.137, 0.488, 0.099], 0.317)
    # the builder lost the grasp to the stray box; the held account keeps it
    assert "AtGrasp(right, peg)" not in labels(graph) and "AtPose(table, peg)" in labels(graph)
    assert "AtGrasp(right, peg)" in labels(kept) and "AtPose(table, peg)" not in labels(kept)
    (edge,) = kept.edges_of(AT_GRASP)
    assert edge.pose is not None
    # opened: the account ends, and the graph is the builder's
    for _ in range(3):
        graph, kept = step([0.137, 0.488, 0.099], 1.0)
    assert kept is graph and "AtGrasp(right, peg)" not in labels(kept)
