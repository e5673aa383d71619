"""OMPL motion planning with FCL validity checking."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from svip.cell.scene import build_model
from svip.collision import CollisionWorld, Shape
from svip.planning.motion import MotionPlanner

START = np.array([0, -0.96, 1.16, 0, -0.3, 0, 1, 0, -0.96, 1.16, 0, -0.3, 0, 1.0])


@pytest.fixture
def planner() -> MotionPlanner:
    return MotionPlanner(CollisionWorld(build_model()))


def centre(world: CollisionWorld, q: np.ndarray) -> np.ndarray:
    world.robot.set_configuration(q)
    return world.robot.data.site("vx300s_left/gripper_centre").xpos.copy()


def test_free_space_motion_is_direct(planner: MotionPlanner) -> None:
    goal = START.copy()
    goal[0] = 0.9
    result = planner.plan("left", START, goal)
    assert result.success and result.reason == "direct"
    np.testing.assert_allclose(result.path[[0, -1]], [START[:6], goal[:6]])


def test_plans_around_an_obstacle_and_every_state_is_free(planner: MotionPlanner) -> None:
    world = planner.world
    goal = START.copy()
    goal[0] = 0.9
    world.set_obstacle(
        "ball",
        Shape("sphere", (0.04,), (centre(world, START) + centre(world, goal)) / 2, np.eye(3)),
    )
    result = planner.plan("left", START, goal, time_limit=5.0)
    assert result.success and result.reason == "planned", result.reason
    path = result.path
    np.testing.assert_allclose(path[0], START[:6])
    np.testing.assert_allclose(path[-1], goal[:6])
    # check the whole path densely, independently of OMPL
    for a, b in itertools.pairwise(path):
        for s in np.linspace(0, 1, 50):
            q = START.copy()
            q[:6] = a + (b - a) * s
            assert not world.in_collision(q)


def test_blocked_goal_and_bad_input_are_reported(planner: MotionPlanner) -> None:
    world = planner.world
    goal = START.copy()
    goal[0] = 0.9
    world.set_obstacle("ball", Shape("sphere", (0.05,), centre(world, goal), np.eye(3)))
    result = planner.plan("left", START, goal)
    assert not result.success and result.reason == "goal in collision"
    assert planner.plan("left", START, goal, ignore=("ball",)).success
    far = START.copy()
    far[0] = 10.0
    assert planner.plan("left", START, far).reason == "goal outside joint limits"
    with pytest.raises(ValueError, match="14 finite"):
        planner.plan("left", START[:10], goal)
    with pytest.raises(ValueError, match="arm must be"):
        planner.plan("middle", START, goal)


def _touching_ball(world: CollisionWorld, q: np.ndarray, overlap: float) -> Shape:
    """A ball beside the left gripper at q whose surface reaches `overlap` m into the arm."""
    where = centre(world, q) + np.array([0.0, 0.0, 0.12])
    lo, hi = 0.001, 0.12
    for _ in range(30):  # the radius at which the ball just touches
        mid = (lo + hi) / 2
        world.set_obstacle("ball", Shape("sphere", (mid,), where, np.eye(3)))
        lo, hi = (mid, hi) if world.distance(q, "ball") > 0 else (lo, mid)
    world.remove_obstacle("ball")
    return Shape("sphere", (hi + overlap,), where, np.eye(3))


def test_start_in_slight_contact_is_left_with_endpoint_slack(planner: MotionPlanner) -> None:
    world = planner.world
    goal = START.copy()
    goal[0] = 0.9
    world.set_obstacle("ball", _touching_ball(world, START, 0.003))
    assert world.in_collision(START)
    strict = planner.plan("left", START, goal)
    assert not strict.success and strict.reason == "start in collision"
    result = planner.plan("left", START, goal, endpoint_slack=0.08)
    assert result.success and "from a start in contact" in result.reason, result.reason
    path = result.path
    np.testing.assert_allclose(path[0], START[:6])
    np.testing.assert_allclose(path[-1], goal[:6])
    assert np.max(np.abs(path[1] - path[0])) <= 0.08 + 1e-9
    for a, b in itertools.pairwise(path[1:]):  # all but the retreat is collision-free
        for s in np.linspace(0, 1, 50):
            q = START.copy()
            q[:6] = a + (b - a) * s
            assert not world.in_collision(q)


def test_deep_collision_is_not_excused_by_endpoint_slack(planner: MotionPlanner) -> None:
    world = planner.world
    goal = START.copy()
    goal[0] = 0.9
    world.set_obstacle("ball", Shape("sphere", (0.1,), centre(world, START), np.eye(3)))
    result = planner.plan("left", START, goal, endpoint_slack=0.08)
    assert not result.success and result.reason == "start in collision"
