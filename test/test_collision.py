"""FCL collision queries on the arms' real meshes."""

from __future__ import annotations

import numpy as np
import pytest

from svip.cell.scene import build_model
from svip.collision import CollisionWorld, Shape, fit_box, fit_cylinder

START = np.array([0, -0.96, 1.16, 0, -0.3, 0, 1, 0, -0.96, 1.16, 0, -0.3, 0, 1.0])


@pytest.fixture(scope="module")
def world() -> CollisionWorld:
    return CollisionWorld(build_model())


def test_start_pose_is_free_and_arm_into_table_collides(world: CollisionWorld) -> None:
    assert not world.in_collision(START)
    q = START.copy()
    q[1], q[2] = 1.2, -0.5  # shoulder forward, elbow down: the forearm goes through the table
    assert world.in_collision(q)


def test_obstacle_distance_shrinks_as_it_approaches_the_gripper(world: CollisionWorld) -> None:
    world.robot.set_configuration(START)
    tip, _ = world.robot.body_pose("vx300s_left/gripper_link")
    far = Shape("sphere", (0.02,), tip + np.array([0.0, 0.0, 0.30]), np.eye(3))
    near = Shape("sphere", (0.02,), tip + np.array([0.0, 0.0, 0.10]), np.eye(3))
    world.set_obstacle("ball", far)
    d_far = world.distance(START, "ball")
    world.set_obstacle("ball", near)
    d_near = world.distance(START, "ball")
    assert 0 < d_near < d_far
    world.set_obstacle("ball", Shape("sphere", (0.02,), tip, np.eye(3)))
    assert world.distance(START, "ball") == 0.0
    assert world.in_collision(START)
    assert not world.in_collision(START, ignore=("ball",))
    world.remove_obstacle("ball")
    with pytest.raises(ValueError, match="unknown obstacle"):
        world.distance(START, "ball")


def test_attached_object_moves_with_the_gripper(world: CollisionWorld) -> None:
    world.robot.set_configuration(START)
    tip, _ = world.robot.body_pose("vx300s_right/gripper_link")
    # a long rod held below the gripper: it reaches the table before the arm does
    rod = Shape("box", (0.01, 0.01, 0.12), tip - np.array([0.0, 0.0, 0.14]), np.eye(3))
    world.set_obstacle("rod", rod)
    world.attach("right", "rod", START)
    assert "rod" not in world.obstacles
    assert not world.in_collision(START)  # a held object does not collide with its own gripper
    low = START.copy()
    low[7 + 1] += 0.35  # shoulder forward: the gripper drops
    world.detach("right")
    assert not world.in_collision(low)
    world.set_obstacle("rod", rod)
    world.attach("right", "rod", START)
    assert world.in_collision(low)
    assert not world.in_collision(low, ignore=("table",))
    world.detach("right")


def test_fitted_shapes_contain_their_clouds() -> None:
    rng = np.random.default_rng(1)
    yaw = 0.6
    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    local = rng.uniform([-0.06, -0.01, 0.015], [0.06, 0.01, 0.02], size=(500, 3))
    cloud = local @ rot.T + [0.1, 0.5, 0.0]
    box = fit_box(cloud)
    assert box.size[0] == pytest.approx(0.065, abs=0.004)
    assert box.size[2] >= 0.01  # extends down to the table
    axis = box.rotation[:, 0]
    assert abs(abs(axis @ rot[:, 0]) - 1) < 1e-3
    pole = fit_cylinder(rng.normal([0, 0.5, 0.15], [0.01, 0.01, 0.08], size=(300, 3)))
    assert pole.kind == "cylinder" and pole.position[2] > 0.05
    with pytest.raises(ValueError, match="at least 5"):
        fit_box(np.zeros((2, 3)))
