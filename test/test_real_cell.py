"""The real cell's driver adapter without ROS (svip.real_cell): the Interbotix drivers' joint
states and commands against the graph's 14 numbers, the same command limits as the simulated
cell's, the camera's frames paired with the segmentation model's labels."""

from __future__ import annotations

import numpy as np
import pytest

from svip.action_layout import ARM_BLOCK, ARM_DOF, ARMS, GRIPPER
from svip.cell.bridge import CellBridge
from svip.config import ConfigError, config_path
from svip.control import JointTrajectory
from svip.control.limits import CommandRejected
from svip.real_cell.adapter import DriverAdapter
from svip.real_cell.frames import FramePairing, graph_depth
from svip.real_cell.interbotix import (
    ArmState,
    arm_state,
    driver_command,
    driver_joint_state,
    motor_from_opening,
    opening_from_finger,
)
from svip.real_cell.settings import load_real_cell_config

EPOCH = 1.8e9  # a driver's wall-clock stamps


@pytest.fixture(scope="module")
def cfg():
    return load_real_cell_config()


@pytest.fixture(scope="module")
def bridge():
    b = CellBridge("id", 0)
    yield b
    b.close()


def adapter_at(bridge, cfg) -> DriverAdapter:
    """An adapter whose two drivers report the simulated cell's start pose."""
    adapter = DriverAdapter(bridge.cell.limits, epoch=EPOCH)
    q, v = bridge.joint_positions(), np.zeros(14)
    for arm in ARMS:
        names, positions, velocities = driver_joint_state(
            ArmState(q[ARM_BLOCK[arm]], v[ARM_BLOCK[arm]]), 0.0, cfg
        )
        adapter.on_arm_state(arm, EPOCH + 0.5, arm_state(names, positions, velocities, cfg))
    return adapter


def test_the_gripper_ends_are_the_aloha_puppets(cfg):
    """The calibration of config/real_cell.yaml: the ALOHA puppet's finger positions (m) and
    gripper motor angles (rad) closed and open, 0 and 1 in the graph."""
    g = cfg.gripper
    assert opening_from_finger(0.01844, g) == pytest.approx(0.0)
    assert opening_from_finger(0.05800, g) == pytest.approx(1.0)
    assert motor_from_opening(0.0, g) == pytest.approx(-0.6213)
    assert motor_from_opening(1.0, g) == pytest.approx(1.4910)
    joints, motor = driver_command(np.array([0.1, -0.9, 1.1, 0.0, -0.3, 0.2, 0.5]), cfg)
    assert joints == pytest.approx([0.1, -0.9, 1.1, 0.0, -0.3, 0.2])
    assert motor == pytest.approx((-0.6213 + 1.4910) / 2)


def test_a_driver_joint_state_is_read_by_name_in_any_order(cfg):
    names = ["right_finger", "gripper", *reversed(cfg.joints), "left_finger"]
    positions = [-0.03, 0.4, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.03]
    state = arm_state(names, positions, [], cfg)
    np.testing.assert_allclose(state.position[:ARM_DOF], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    assert state.position[ARM_DOF] == pytest.approx((0.03 - 0.01844) / (0.058 - 0.01844))
    np.testing.assert_array_equal(state.velocity, np.zeros(7))
    with pytest.raises(ValueError, match=r"lacks \['elbow'\]"):
        arm_state([n for n in names if n != "elbow"], positions[:-1], [], cfg)
    with pytest.raises(ValueError, match="9 joint names but 8 positions"):
        arm_state(names, positions[:-1], [], cfg)
    with pytest.raises(ValueError, match=r"non-finite values for \['waist'\]"):
        arm_state(names, [*positions[:-2], float("nan"), 0.03], [], cfg)


def test_no_command_is_taken_before_both_arms_were_heard(bridge, cfg):
    adapter = DriverAdapter(bridge.cell.limits, epoch=EPOCH)
    assert adapter.tick() is None and adapter.joint_state() is None
    with pytest.raises(ValueError, match="left and right arm driver"):
        adapter.submit_action(bridge.cell.command)
    with pytest.raises(ValueError, match="before the adapter's start"):
        adapter.graph_time(EPOCH - 1.0)


def test_the_adapter_refuses_what_the_bridge_refuses_with_the_same_words(bridge, cfg):
    """One set of checks (svip.control.limits) behind both: each bad command is refused by the
    simulated cell's bridge and the real cell's adapter with the same message."""
    adapter = adapter_at(bridge, cfg)
    start = bridge.cell.command
    np.testing.assert_allclose(adapter.applied, bridge.joint_positions())  # holds where it is
    q = bridge.joint_positions()[ARM_BLOCK["left"]][:ARM_DOF]
    beyond, jump, gripper = start.copy(), start.copy(), start.copy()
    beyond[0] = 5.0
    jump[1] += 0.5
    gripper[GRIPPER["right"]] = 1.5
    for action in (beyond, jump, gripper, start[:13]):
        with pytest.raises(ValueError) as sim:
            bridge.submit_action(action)
        with pytest.raises(ValueError) as real:
            adapter.submit_action(action)
        assert type(sim.value) is type(real.value)
        if isinstance(sim.value, CommandRejected):  # the jump is from each one's own command
            assert str(real.value).split(" target")[0] == str(sim.value).split(" target")[0]
    for name, trajectory in (
        ("range", JointTrajectory([0.0, 2.0], [q, [*q[:2], 3.5, *q[3:]]])),
        ("fast", JointTrajectory([0.0, 0.05], [q, q + 0.5])),
        ("long", JointTrajectory([0.0, 1e6], [q, q])),
    ):
        with pytest.raises(ValueError) as sim:
            bridge.submit_trajectory("left", trajectory)
        with pytest.raises(ValueError) as real:
            adapter.submit_trajectory("left", trajectory)
        assert str(real.value).split(" rad")[0] == str(sim.value).split(" rad")[0], name
    np.testing.assert_allclose(adapter.tick(), adapter.applied)  # nothing moved


def test_a_trajectory_is_streamed_one_control_step_at_a_time(bridge, cfg):
    adapter = adapter_at(bridge, cfg)
    q0 = adapter.applied[ARM_BLOCK["right"]].copy()
    goal = q0.copy()
    goal[:ARM_DOF] += [0.3, -0.2, 0.2, 0.1, 0.1, -0.3]
    goal[ARM_DOF] = 1.0
    trajectory = JointTrajectory.from_path(
        np.stack([q0, goal]), np.r_[bridge.cell.limits.velocity * 0.5, 1.0]
    )
    adapter.submit_trajectory("right", trajectory)
    assert adapter.status(EPOCH + 1.0).busy_arms == ["right"]
    sent = [adapter.tick() for _ in range(int(trajectory.duration / 0.02) + 5)]
    steps = np.abs(np.diff(np.stack([q0, *(s[ARM_BLOCK["right"]] for s in sent)]), axis=0))
    assert np.all(steps[:, :ARM_DOF] <= bridge.cell.limits.step + 1e-9)
    np.testing.assert_allclose(sent[-1][ARM_BLOCK["right"]], goal, atol=1e-9)
    np.testing.assert_allclose(sent[-1][ARM_BLOCK["left"]], adapter.measured()[ARM_BLOCK["left"]])
    status = adapter.status(EPOCH + 3.0)
    assert status.control_steps == len(sent) and status.time == pytest.approx(3.0)
    _, motor = driver_command(sent[-1][ARM_BLOCK["right"]], cfg)
    assert motor == pytest.approx(1.4910)


def test_the_joint_state_is_stamped_on_the_graphs_clock(bridge, cfg):
    adapter = adapter_at(bridge, cfg)
    t, q, _ = adapter.joint_state()
    assert t == pytest.approx(0.5)
    np.testing.assert_allclose(q, bridge.joint_positions(), atol=1e-9)


def test_labels_pair_with_the_depth_frame_of_their_stamp():
    pairing = FramePairing(pair_tolerance_s=0.02, frame_rate_hz=10.0)
    depth = np.full((4, 6), 800, np.uint16)
    labels = np.ones((4, 6), np.uint8)
    assert pairing.add_labels(1.0, "cam", labels) is None  # no depth yet
    for k in range(6):
        pairing.add_depth(1.0 + k / 30, "cam", depth + k)
    pair = pairing.add_labels(1.0 + 1 / 30 + 0.005, "cam", labels)
    assert pair.stamp == pytest.approx(1.0 + 1 / 30) and pair.depth[0, 0] == 801
    assert pairing.add_labels(1.0 + 2 / 30, "cam", labels) is None  # within the frame period
    assert pairing.add_labels(1.0 + 3 / 30, "cam", labels) is None
    pair = pairing.add_labels(1.0 + 4 / 30, "cam", labels)  # a frame period after the first
    assert pair.stamp == pytest.approx(1.0 + 4 / 30) and pair.depth[0, 0] == 804
    # a 30 fps stream comes out at 10 Hz: every third frame
    pairing = FramePairing(pair_tolerance_s=0.02, frame_rate_hz=10.0)
    out = []
    for k in range(30):
        pairing.add_depth(k / 30, "cam", depth)
        out.append(pairing.add_labels(k / 30, "cam", labels) is not None)
    assert sum(out) == 10 and out[::3] == [True] * 10
    pairing.add_depth(2.0, "cam", depth)
    assert pairing.add_labels(2.5, "cam", labels) is None  # too far from any depth frame
    with pytest.raises(ValueError, match="labels of 3x4 for a depth frame of 6x4"):
        pairing.add_labels(2.0, "cam", labels[:, :3])
    with pytest.raises(ValueError, match="labels in frame 'other'"):
        pairing.add_labels(2.0, "other", labels)


def test_depth_of_another_unit_is_rescaled_to_millimetres():
    raw = np.array([[0, 1000, 8000, 65535]], np.uint16)  # 0.1 mm units (a D405's)
    np.testing.assert_array_equal(graph_depth(raw, 0.0001), [[0, 100, 800, 6554]])
    np.testing.assert_array_equal(graph_depth(raw, 0.001), raw)
    np.testing.assert_array_equal(graph_depth(np.array([[7000]]), 0.01), [[0]])  # 70 m: none


def test_a_bad_config_is_named(tmp_path):
    source = config_path("real_cell.yaml").read_text()
    bad = tmp_path / "real_cell.yaml"
    bad.write_text(source.replace("finger_open: 0.05800", "finger_open: 0.01844"))
    with pytest.raises(ConfigError, match="open and closed must differ"):
        load_real_cell_config(str(bad))
    bad.write_text(source.replace("  joints: [waist,", "  joints: ["))
    with pytest.raises(ConfigError, match="'joints' must be 6 joint names"):
        load_real_cell_config(str(bad))
    bad.write_text(source.replace("arms:", "armz:"))
    with pytest.raises(ConfigError, match="unknown keys"):
        load_real_cell_config(str(bad))
