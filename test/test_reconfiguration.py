"""Insertion and Reconfiguration (setups_combined.yaml `reconfiguration`): insert, then put the
joined pair on a pad. The setup places the peg and socket off the pad and brings the pad and
the goal; the referee judges the joined pair on the pad on the simulator's true poses: the
socket resting on the pad, the peg over it, and the peg still touching the socket."""

from __future__ import annotations

import argparse

import mujoco
import numpy as np
import pytest

from svip.cell.env import Cell
from svip.cell.objects import BoxShape
from svip.cell.setups import sample_setup, setup_entry, setup_goal, setup_regions
from svip.commands.eval_svip import run_regions, task_regions
from svip.evaluation.referee import Referee
from svip.scene_graph.settings import Region

SETUP, TASK = "reconfiguration", "combined"
GOAL = setup_goal(SETUP, TASK)
PAIR = "(and (On socket pad) (On peg pad) (Contact peg socket))"


def pad() -> Region:
    (text,) = setup_regions(SETUP, TASK)
    return Region.parse(text)


def footprint_corners(name: str, x: float, y: float, yaw: float) -> np.ndarray:
    from svip.cell.cell_config import cell_config

    shape = cell_config().objects[name].shape
    assert isinstance(shape, BoxShape)
    hx, hy = shape.footprint_half
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.array([[hx, hy], [hx, -hy], [-hx, hy], [-hx, -hy]])
    return local @ np.array([[c, s], [-s, c]]) + [x, y]


def test_the_setup_brings_its_goal_and_a_pad_the_pair_fits() -> None:
    assert GOAL == "(and (DoneBiOp insert) (On socket pad) (On peg pad) (Contact peg socket))"
    region = pad()
    assert region.name == "pad" and not region.container and region.z == 0.0
    # the joined pair, 0.22 m end to end along its axis (centres 0.10 m apart), fits the pad
    assert 2 * region.half_x >= 0.22 + 0.04


def test_the_setup_samples_what_it_says() -> None:
    """Development seeds 7000-7099: each object inside its box, lying flat at yaw 0, no corner
    of either footprint on the pad (the goal does not hold at the start), seeds differ."""
    boxes = setup_entry(SETUP, TASK)["objects"]
    region = pad()
    seen = set()
    for seed in range(7000, 7100):
        placement = sample_setup(SETUP, seed, task=TASK)
        assert tuple(placement.objects) == ("peg", "socket")
        for name, pose in placement.objects.items():
            box = boxes[name]
            assert box["x"][0] <= pose.x <= box["x"][1], (seed, name, pose)
            assert box["y"][0] <= pose.y <= box["y"][1], (seed, name, pose)
            assert pose.yaw == 0.0
            corners = footprint_corners(name, pose.x, pose.y, pose.yaw)
            assert not any(region.contains_xy(c) for c in corners), (seed, name, pose)
        seen.add((placement.pose("peg").x, placement.pose("socket").y))
    assert len(seen) == 100


def test_the_run_takes_the_setups_pad_unless_given_one_of_that_name() -> None:
    args = argparse.Namespace(task=TASK, setup=SETUP, region=None)
    assert run_regions(args) == ("pad:0.0,0.34,0.16,0.05",)
    names = [r.name for r in task_regions(args)]
    assert names == ["pad", "bin"]  # the setup's pad, the task's fixture
    args.region = ["pad:0.1,0.3,0.2,0.06"]
    assert run_regions(args) == ("pad:0.1,0.3,0.2,0.06",)
    # a setup that brings no region, and a run without --task, take --region's only
    assert run_regions(argparse.Namespace(task=TASK, setup="multiple-instructions")) == ()
    assert run_regions(argparse.Namespace(setup="id", region=["p:0,0.3,0.1,0.1"])) == (
        "p:0,0.3,0.1,0.1",
    )


@pytest.fixture
def cell() -> Cell:
    cell = Cell(on_limit="clip", task=TASK)
    cell.reset(SETUP, 7000)
    return cell


def place(cell: Cell, name: str, xyz) -> None:
    adr = cell._object_qpos_adr(name)
    cell.data.qpos[adr : adr + 3] = xyz
    cell.data.qpos[adr + 3 : adr + 7] = (1.0, 0.0, 0.0, 0.0)
    dof = int(cell.model.jnt_dofadr[cell.model.joint(cell.cfg.objects[name].joint).id])
    cell.data.qvel[dof : dof + 6] = 0.0
    mujoco.mj_forward(cell.model, cell.data)


def settle(cell: Cell, seconds: float = 1.0) -> None:
    for _ in range(round(seconds / cell.cfg.control_dt)):
        cell.step(cell.command)


def put_pair_down(cell: Cell, socket_x: float, socket_y: float, along: float) -> None:
    """The socket resting at (x, y) along world x, the peg `along` from its centre on its axis
    (0.100 is where a carry of both arms down onto the table and their release left it,
    docs/decisions.md), the arms away."""
    z = cell.rest_z("socket")
    place(cell, "socket", [socket_x, socket_y, z])
    place(cell, "peg", [socket_x + along, socket_y, z])
    settle(cell)


def test_the_referee_sees_the_joined_pair_on_the_pad(cell: Cell) -> None:
    referee = Referee(cell, regions=(pad(),))
    assert not referee.goal_holds(PAIR)  # as sampled: behind the pad
    put_pair_down(cell, -0.05, 0.34, 0.101)
    peg = cell.object_state("peg").position
    # the peg's far end sank onto the pad; its inner end stays in the socket's mouth
    assert peg[2] < cell.rest_z("socket")
    assert peg[0] - cell.object_state("socket").position[0] > 0.09
    assert referee.goal_holds(PAIR)
    # never inserted in this trial: the insertion's own rule (the peg on the pin) is not met
    assert not referee.goal_holds(GOAL)


def test_a_peg_out_of_the_socket_or_a_socket_off_the_pad_fails(cell: Cell) -> None:
    referee = Referee(cell, regions=(pad(),))
    # the peg fallen out, lying on the pad 2 cm beyond the socket's mouth: on the pad, alone
    socket_x = -0.05
    place(cell, "socket", [socket_x, 0.34, cell.rest_z("socket")])
    place(cell, "peg", [socket_x + 0.14, 0.34, cell.rest_z("peg")])
    settle(cell, 0.5)
    assert referee.goal_holds("(and (On socket pad) (On peg pad))")
    assert not referee.goal_holds("(Contact peg socket)")
    assert not referee.goal_holds(PAIR)
    # the pair joined but set down behind the pad
    put_pair_down(cell, -0.05, 0.47, 0.101)
    assert referee.goal_holds("(Contact peg socket)")
    assert not referee.goal_holds("(On socket pad)") and not referee.goal_holds(PAIR)


def test_contact_names_objects_the_referee_knows(cell: Cell) -> None:
    referee = Referee(cell, regions=(pad(),))
    with pytest.raises(ValueError, match="no object 'wheel'"):
        referee.goal_holds("(Contact peg wheel)")


# -- the planner and the carry ---------------------------------------------------------------


@pytest.fixture(scope="module")
def planner():
    from svip.cell.tasks import task_spec
    from svip.planning.assembly import PlannerSources, build_planner

    planner = build_planner(PlannerSources(skills=task_spec(TASK).skills))
    planner.regions = task_regions(argparse.Namespace(task=TASK, setup=SETUP, region=None))
    return planner


def perceived(seed: int):
    from svip.cell.bridge import CellBridge
    from svip.execution.cell import InProcessCell

    bridge = CellBridge(SETUP, seed, on_limit="clip", task=TASK)
    try:
        return InProcessCell(bridge).observe()[0]
    finally:
        bridge.close()


def test_the_goal_plans_to_a_sequence_that_ends_with_the_pair_on_the_pad(planner) -> None:
    """Pick both parts, insert, then both arms set the joined pair down on the pad: the
    insertion leaves the arms where it ends, the parts in contact (Joined), and place-joined
    is the only action that puts a held part of a joined pair down (development seed 7000)."""
    result = planner.plan(perceived(7000), GOAL, time_limit=60, seed=7000)
    assert result.solved, result.reason
    skeleton = result.plan.skeleton()
    assert skeleton[-2:] == ["insert", "place-joined(left,socket)"], skeleton
    assert skeleton.count("pick(left,socket)") == skeleton.count("pick(right,peg)") == 1
    last = result.plan.steps[-1]
    assert last.arguments["?r"] == "pad" and last.arguments["?o2"] == "peg"
    region = pad()
    p, p2 = (np.asarray(last.values[k]) for k in ("?p", "?p2"))
    assert region.contains_xy(p) and region.contains_xy(p2)
    # the pair as the insertion joins it: centres about 0.10 m apart, side by side in x
    assert 0.08 < np.linalg.norm(p2[:2] - p[:2]) < 0.12 and abs(p2[0] - p[0]) > 0.08
    paths = last.values["?t"]["paths"]
    assert set(paths) == {"left", "right"} and len(paths["left"]) == len(paths["right"])
    # what the graph's monitor is asked to see after it, and the console is shown of it
    from svip.execution.remote import summarize

    summary = summarize(last, planner.domain)
    assert {"(On socket pad)", "(On peg pad)", "(HandEmpty left)", "(HandEmpty right)"} <= set(
        summary.subgoal
    )
    assert set(summary.paths) == {"left", "right"}


def test_the_insertion_alone_still_ends_the_insertion_plan(planner) -> None:
    """The insertion's goal is planned as before: nothing after the insert (the new effects,
    the arms at its end and the parts in contact, add nothing to a plan that ends there)."""
    result = planner.plan(perceived(7000), "(DoneBiOp insert)", time_limit=60, seed=7000)
    assert result.solved, result.reason
    assert result.plan.skeleton()[-1] == "insert" and "place-joined" not in " ".join(
        result.plan.skeleton()
    )


def test_both_arms_carry_the_inserted_pair_onto_the_pad_and_it_stays_joined() -> None:
    """The scripted insertion (the demonstrations' script) joins the parts in the air; the
    carry of both grippers by one shift on one clock (svip.primitives.joined_carry,
    joined_timing) lowers the pair onto the pad, each gripper opens in turn and backs off:
    the referee sees the insertion done, the socket on the pad, the peg over it and in it."""
    from svip.action_layout import ARM_JOINTS, GRIPPER
    from svip.cell.cell_config import cell_config
    from svip.demos.scripted import DemoConfig, run_episode
    from svip.primitives import back_off_trajectory, joined_carry, joined_timing, timed

    cell = Cell(on_limit="clip", task=TASK)
    result = run_episode(cell, SETUP, 7000, DemoConfig.load())
    # the combined task completes no one skill: its insertion by the insertion's rule
    assert not result.failure and cell.skill_done("insert"), result.max_reward
    referee = Referee(cell, regions=(pad(),))
    region = pad()
    socket, peg = cell.object_state("socket").position, cell.object_state("peg").position
    floor = min(socket[2] - cell.rest_z("socket"), peg[2] - cell.rest_z("peg"))
    shift = np.r_[np.array([region.x - 0.05, region.y]) - socket[:2], 0.003 - floor]
    q = cell.qpos()
    arms = ("left", "right")
    velocity = np.asarray(cell_config().velocity_limits)

    def run(trajectories) -> None:
        starts = {a: t for a, t in trajectories.items()}
        end = max(t.duration for t in starts.values())
        t = 0.0
        while t < end + 0.5:
            t += cell.cfg.control_dt
            command = cell.command
            for arm, trajectory in starts.items():
                sample = trajectory.sample(min(t, trajectory.duration))
                command[ARM_JOINTS[arm]] = sample[:6]
                command[GRIPPER[arm]] = sample[6]
            cell.step(command)

    paths = joined_carry({a: q[ARM_JOINTS[a]] for a in arms}, shift)
    run(joined_timing(paths, 0.0, velocity, 0.3))
    for arm in ("right", "left"):
        here = cell.qpos()
        path = np.vstack([here[ARM_JOINTS[arm]]] * 2)
        run({arm: timed(path, np.array([here[GRIPPER[arm]], 1.0]), velocity, 0.5)})
    for arm in arms:
        run({arm: back_off_trajectory(arm, cell.qpos()[ARM_JOINTS[arm]], velocity, 0.08, 0.5)})
    assert referee.goal_holds(GOAL), (
        cell.object_state("socket").position,
        cell.object_state("peg").position,
    )


def test_the_published_cloud_gives_the_graph_the_peg_in_the_socket_as_perceived() -> None:
    """The pair set down on the pad, the arms away: perceive() completes the peg, hidden in
    the socket's mouth, on its model's top face, and its points come within Contact's 2 cm of
    the socket's. The perception node's cloud (svip.perception.published) carries each object's
    cloud, so that the planner node's scene, read back from it, sees (Contact peg socket) as
    the in-process scene does; the frame's own scene cloud, as published before, did not."""
    from svip.bags.episode import ObjectSample
    from svip.cell.bridge import CellBridge
    from svip.execution.remote import perception_from_parts
    from svip.perception.clouds import perceive
    from svip.perception.published import published_cloud
    from svip.planning.scene import PlanningScene

    bridge = CellBridge(SETUP, 7000, on_limit="clip", task=TASK)
    try:
        put_pair_down(bridge.cell, -0.05, 0.34, 0.101)
        seen = perceive(bridge.capture(), bridge.perception)
        q = bridge.joint_positions()
    finally:
        bridge.close()
    samples = {
        name: ObjectSample(c, seen.object_half_extents[name], seen.object_yaw[name], 1)
        for name, c in seen.object_centres.items()
        if c is not None
    }

    def contact(perception) -> bool:
        graph = PlanningScene.from_perception(perception, q).scene_graph()
        return any(e.predicate == "Contact" for e in graph.edges)

    assert contact(seen)
    points, labels = published_cloud(seen)
    rebuilt = perception_from_parts(points, labels, samples, 1.0)
    for name in ("peg", "socket"):
        np.testing.assert_allclose(rebuilt.object_clouds[name], seen.object_clouds[name])
    assert contact(rebuilt)
    assert not contact(perception_from_parts(seen.scene_cloud, seen.labels, samples, 1.0))
