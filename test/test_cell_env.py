"""InsertionCell: reset, the contact reward built in real physics, command checks."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from svip.cell.env import CommandRejected, InsertionCell
from svip.cell.setups import ObjectPose, Setup


@pytest.fixture(scope="module")
def cell() -> InsertionCell:
    return InsertionCell()


def place(cell: InsertionCell, name: str, position: list[float], yaw: float = 0.0) -> None:
    adr = cell._object_qpos_adr(name)
    cell.data.qpos[adr : adr + 3] = position
    cell.data.qpos[adr + 3 : adr + 7] = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
    cell.data.qvel[:] = 0.0


def test_reset_places_start_pose_and_objects(cell: InsertionCell) -> None:
    s = cell.reset("id", 7)
    q = cell.qpos()
    assert q.shape == (14,)
    np.testing.assert_allclose(q[0:6], [0, -0.96, 1.16, 0, -0.3, 0])
    np.testing.assert_allclose(q[7:13], [0, -0.96, 1.16, 0, -0.3, 0])
    np.testing.assert_allclose(q[[6, 13]], (0.02239 - 0.021) / 0.036)
    for name in ("peg", "socket"):
        pose = s.pose(name)
        np.testing.assert_allclose(cell.object_state(name).position[:2], [pose.x, pose.y])
    assert cell.step_count == 0 and cell.time == 0.0 and not cell.success


def test_step_is_fifty_hertz(cell: InsertionCell) -> None:
    cell.reset("id", 0)
    for _ in range(5):
        cell.step(cell.start_command)
    assert cell.time == pytest.approx(0.1)
    assert cell.step_count == 5


def test_objects_lying_on_the_table_give_zero(cell: InsertionCell) -> None:
    cell.reset("xyh-ood", 3)
    rewards = [cell.step(cell.start_command) for _ in range(25)]
    assert rewards == [0] * 25
    # They really lie on the table: each touches it.
    table = cell.model.geom("table").id
    touching = {
        g
        for k in range(cell.data.ncon)
        for g in (cell.data.contact.geom1[k], cell.data.contact.geom2[k])
        if table in (cell.data.contact.geom1[k], cell.data.contact.geom2[k])
    }
    assert set(cell.object_geom_ids("peg")) & touching
    assert set(cell.object_geom_ids("socket")) & touching


def test_peg_against_the_pin_gives_four(cell: InsertionCell) -> None:
    cell.reset("id", 0)
    # Socket lifted off the table, channel along x; the peg slid in from +x until its tip
    # presses the pin's end (pin half-length 0.04, peg half-length 0.06).
    place(cell, "socket", [-0.05, 0.5, 0.2])
    place(cell, "peg", [-0.05 + 0.10 - 0.001, 0.5, 0.2])
    mujoco.mj_forward(cell.model, cell.data)
    assert cell.reward() == 4


def test_peg_in_the_socket_short_of_the_pin_gives_three(cell: InsertionCell) -> None:
    cell.reset("id", 0)
    place(cell, "socket", [-0.05, 0.5, 0.2])
    # 2 cm short of the pin, resting on the socket's bottom plate (socket-1 top at z - 0.018).
    place(cell, "peg", [-0.05 + 0.12, 0.5, 0.2 - 0.018 + 0.01 - 0.0005])
    mujoco.mj_forward(cell.model, cell.data)
    assert cell.reward() == 3


def test_peg_held_against_the_pin_in_physics_gives_four(cell: InsertionCell) -> None:
    """The peg pushed against the pin by a force while the socket is held still: reward 4 on
    every control step, computed from the contacts the physics produces."""
    cell.reset("id", 0)
    place(cell, "socket", [-0.05, 0.5, 0.2])
    place(cell, "peg", [-0.05 + 0.10 + 0.002, 0.5, 0.2])
    peg = cell.model.body("peg").id
    socket_adr = cell._object_qpos_adr("socket")
    held = cell.data.qpos[socket_adr : socket_adr + 7].copy()
    rewards = []
    for _ in range(10):
        # A hand pushes the peg toward -x and carries its weight; the socket is held.
        cell.data.xfrc_applied[peg, :3] = [-2.0, 0.0, 0.05 * 9.81]
        rewards.append(cell.step(cell.command))
        cell.data.qpos[socket_adr : socket_adr + 7] = held
        cell.data.qvel[cell.model.jnt_dofadr[cell.model.joint("blue_socket_joint").id] :][:6] = 0
    cell.data.xfrc_applied[:] = 0.0
    assert rewards[-5:] == [4] * 5
    assert cell.success


def _snapshot(cell: InsertionCell) -> tuple[np.ndarray, float, np.ndarray]:
    return cell.data.qpos.copy(), cell.time, cell.command


@pytest.mark.parametrize(
    "action",
    [np.zeros(13), np.zeros(15), np.zeros((2, 7)), [], "fourteen"],
    ids=["13", "15", "2x7", "empty", "string"],
)
def test_wrong_length_is_rejected_and_nothing_moves(cell: InsertionCell, action: object) -> None:
    cell.reset("id", 1)
    before = _snapshot(cell)
    with pytest.raises(ValueError, match="14 numbers"):
        cell.step(action)  # type: ignore[arg-type]
    after = _snapshot(cell)
    np.testing.assert_array_equal(before[0], after[0])
    assert before[1] == after[1]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_is_rejected_even_when_clipping(bad: float) -> None:
    for mode in ("reject", "clip"):
        cell = InsertionCell(on_limit=mode)
        cell.reset("id", 1)
        action = cell.start_command
        action[3] = bad
        before = cell.data.qpos.copy()
        with pytest.raises(ValueError, match="non-finite"):
            cell.step(action)
        np.testing.assert_array_equal(before, cell.data.qpos)
        assert cell.time == 0.0


def test_beyond_position_limits_is_rejected_and_arms_do_not_move(cell: InsertionCell) -> None:
    cell.reset("id", 1)
    for _ in range(3):
        cell.step(cell.start_command)
    before = _snapshot(cell)
    action = cell.start_command
    action[1] = -1.9  # left shoulder lower limit -1.85005
    with pytest.raises(CommandRejected, match=r"left shoulder target -1\.9000 outside"):
        cell.step(action)
    action = cell.start_command
    action[13] = 1.2  # right gripper above 1
    with pytest.raises(CommandRejected, match="right gripper"):
        cell.step(action)
    after = _snapshot(cell)
    np.testing.assert_array_equal(before[0], after[0])
    np.testing.assert_array_equal(before[2], after[2])
    assert before[1] == after[1]


def test_too_fast_a_command_is_rejected(cell: InsertionCell) -> None:
    cell.reset("id", 1)
    action = cell.start_command
    action[7] += 0.2  # right waist: pi rad/s allows 0.0628 rad in 0.02 s
    with pytest.raises(CommandRejected, match=r"right waist target moves 0\.2000 rad"):
        cell.step(action)
    assert cell.time == 0.0
    action[7] = cell.start_command[7] + 0.06  # within the limit
    cell.step(action)
    assert cell.command[7] == pytest.approx(cell.start_command[7] + 0.06)


def test_clip_mode_clips_into_the_limits() -> None:
    cell = InsertionCell(on_limit="clip")
    cell.reset("id", 1)
    action = cell.start_command
    action[0] = 3.0  # far beyond one step
    action[6] = 2.0  # gripper above 1
    cell.step(action)
    assert cell.command[0] == pytest.approx(math.pi * 0.02, rel=1e-4)
    assert cell.command[6] == 1.0


def test_unknown_limit_mode() -> None:
    with pytest.raises(ValueError, match="on_limit"):
        InsertionCell(on_limit="ignore")


def test_unsafe_scene_has_a_standing_pole() -> None:
    cell = InsertionCell()
    s = cell.reset("unsafe", 4)
    assert cell.object_names == ("peg", "socket", "pole")
    assert len(cell.object_geom_ids("pole")) == 1
    for _ in range(100):
        cell.step(cell.start_command)
    pole = cell.object_state("pole")
    np.testing.assert_allclose(pole.position, [s.pose("pole").x, s.pose("pole").y, 0.15], atol=2e-3)
    # Back to a scene without the pole.
    cell.reset("id", 0)
    assert cell.object_names == ("peg", "socket")
    with pytest.raises(ValueError, match="no pole"):
        cell.object_geom_ids("pole")


def test_reset_to_a_constructed_setup(cell: InsertionCell) -> None:
    placement = Setup(
        "id", 0, {"peg": ObjectPose(0.15, 0.5, 0.3), "socket": ObjectPose(-0.15, 0.45, -0.2)}
    )
    cell.reset_to(placement)
    q = cell.object_state("peg").quaternion
    assert 2 * math.atan2(q[3], q[0]) == pytest.approx(0.3)


def test_object_geom_ids_name_the_mjcf_geoms(cell: InsertionCell) -> None:
    names = [cell.model.geom(g).name for g in cell.object_geom_ids("socket")]
    assert names == ["socket-1", "socket-2", "socket-3", "socket-4", "pin"]
    with pytest.raises(ValueError, match="unknown object"):
        cell.object_geom_ids("cup")


def test_scene_variants_are_cached_and_pads_do_not_collide() -> None:
    from dataclasses import replace

    from svip.cell.cell_config import PadSpec, cell_config
    from svip.cell.scene import SceneVariant, build_model, build_spec

    assert build_model(SceneVariant()) is build_model(SceneVariant())
    assert build_model(SceneVariant(objects=("pole",))) is not build_model(SceneVariant())
    cfg = replace(
        cell_config(), pads=(PadSpec("goal", 0.0, 0.4, 0.05, 0.04, (0.1, 0.8, 0.1, 1.0)),)
    )
    model = build_spec(SceneVariant(objects=("bin",), pads=True), cfg).compile()
    pad = model.geom("pad/goal").id
    assert model.geom_contype[pad] == 0 and model.geom_conaffinity[pad] == 0
    np.testing.assert_allclose(model.geom_pos[pad][:2], [0.0, 0.4])
    walls = [model.geom(f"bin/wall-{i}").id for i in range(1, 5)]
    assert all(model.geom_contype[w] == 1 for w in walls)
    assert model.nq == 30  # pads and bin are fixed: no new degrees of freedom


def test_cell_with_pads_and_bin_keeps_them_across_an_unsafe_reset() -> None:
    from svip.cell.scene import SceneVariant

    cell = InsertionCell(scene=SceneVariant(objects=("bin",)))
    cell.reset("unsafe", 0)
    assert cell.model.geom("bin/floor").id >= 0 and "pole" in cell.object_names
    cell.reset("id", 0)
    assert cell.model.geom("bin/floor").id >= 0 and "pole" not in cell.object_names
