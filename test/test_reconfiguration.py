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
