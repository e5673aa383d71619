"""svip.learning.grasp_accuracy: a sampled grasp is scored in its best form under the object's
yaw symmetry (config/objects.yaml): a cube's quarter turns, a box's half turn, a cylinder's any
turn; the best form is chosen by position and rotation together."""

from __future__ import annotations

import numpy as np
import pytest

from svip.cell.objects import object_registry
from svip.learning.grasp_accuracy import axis_rotation, symmetric_grasp_errors, symmetry_turns

UP = np.array([0.0, 0.0, 1.0])
CENTRE = np.array([0.1, 0.5, 0.02])
# a top-down grasp: the gripper's x along the world's x, its z (approach) pointing down
TOP_DOWN = axis_rotation(np.array([1.0, 0.0, 0.0]), np.pi)


def turned(position: np.ndarray, rotation: np.ndarray, angle: float, centre=CENTRE):
    """The grasp turned by `angle` about the up axis through `centre`."""
    turn = axis_rotation(UP, angle)
    return (position - centre) @ turn.T + centre, turn @ rotation


def errors(position, rotation, demo_p, demo_r, symmetry: int, reach: float = 0.02):
    e = symmetric_grasp_errors(
        position[None], rotation[None], demo_p, demo_r, CENTRE, UP, symmetry, reach
    )
    return float(e.position_m[0]) * 1000.0, float(e.rotation_deg[0])


def test_a_cube_grasp_a_quarter_turn_off_is_right_for_the_cube_not_for_a_box() -> None:
    demo_p = CENTRE + np.array([0.0, 0.0, 0.08])  # above the cube's centre
    sample_p, sample_r = turned(demo_p, TOP_DOWN, np.pi / 2)
    mm, deg = errors(sample_p, sample_r, demo_p, TOP_DOWN, symmetry=4)
    assert mm == pytest.approx(0.0, abs=1e-6) and deg == pytest.approx(0.0, abs=1e-4)
    # with a box's half turn only, the same grasp is a quarter turn off
    mm, deg = errors(sample_p, sample_r, demo_p, TOP_DOWN, symmetry=2)
    assert deg == pytest.approx(90.0, abs=1e-4)
    # the project's cube is declared so
    assert object_registry()["cube"].yaw_symmetry == 4


def test_the_form_is_chosen_by_position_and_rotation_together() -> None:
    """A grasp at the cube's centre is at the same place in every form: a sample at the
    demonstrated turn, 2 mm off, whose half-turned form lands 1 mm from the demonstration
    (the cloud's centre is 1.5 mm off), is scored in its own form (0 deg), where choosing by
    position alone took the turned one (180 deg)."""
    demo_p = CENTRE + np.array([-0.0015, 0.0, 0.08])
    sample_p = demo_p + np.array([0.002, 0.0, 0.0])
    mm, deg = errors(sample_p, TOP_DOWN, demo_p, TOP_DOWN, symmetry=2)
    assert deg == pytest.approx(0.0, abs=1e-4) and mm == pytest.approx(2.0, abs=1e-6)
    other_p, _ = turned(sample_p, TOP_DOWN, np.pi)
    assert np.linalg.norm(other_p - demo_p) < np.linalg.norm(sample_p - demo_p)  # the trap


def test_a_box_grasped_at_its_other_end_is_right_for_a_box_not_without_symmetry() -> None:
    # the peg grasped 4 cm from its centre along its long axis, and at the other end
    demo_p = CENTRE + np.array([0.04, 0.0, 0.08])
    sample_p, sample_r = turned(demo_p, TOP_DOWN, np.pi)
    mm, deg = errors(sample_p, sample_r, demo_p, TOP_DOWN, symmetry=2, reach=0.06)
    assert mm == pytest.approx(0.0, abs=1e-6) and deg == pytest.approx(0.0, abs=1e-4)
    mm, deg = errors(sample_p, sample_r, demo_p, TOP_DOWN, symmetry=1, reach=0.06)
    assert mm == pytest.approx(80.0, abs=1e-6) and deg == pytest.approx(180.0, abs=1e-4)


def test_a_cylinder_is_the_same_at_any_turn() -> None:
    demo_p = CENTRE + np.array([0.0, 0.0, 0.08])
    sample_p, sample_r = turned(demo_p, TOP_DOWN, np.radians(37.0))
    _, deg = errors(sample_p, sample_r, demo_p, TOP_DOWN, symmetry=0)
    assert deg <= 2.5  # the continuous symmetry is scored every 5 degrees
    assert symmetry_turns(0) == 72 and symmetry_turns(4) == 4
    with pytest.raises(ValueError, match="yaw_symmetry must be an integer >= 0"):
        symmetry_turns(-2)
    with pytest.raises(ValueError, match="reach must be >= 0"):
        errors(sample_p, sample_r, demo_p, TOP_DOWN, symmetry=2, reach=-1.0)
