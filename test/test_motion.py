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
    # the planner's promise, checked here on its own: every configuration of the path at
    # most check_step_rad apart in any joint is free
    for a, b in itertools.pairwise(path):
        count = int(np.ceil(np.max(np.abs(b - a)) / planner.check_step_rad)) + 1
        for s in np.linspace(0, 1, count):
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
    assert not result.start_blocked and not result.timed_out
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
    assert result.start_blocked and not result.timed_out


# The planner holds the tilt bound at the states it checks, `resolution` of the extent apart;
# between two of them the tilt may pass the bound by its change over one such step. The test
# samples 30 states a segment, finer than that: 2.8e-6 rad over the bound was seen once on a
# loaded machine (the simplification's time limit gives another path under load).
CHECKED_STEP_TILT = 1e-3  # rad


def held_tilts(world: CollisionWorld, start: np.ndarray, path: np.ndarray) -> list[float]:
    tilts = []
    for a, b in itertools.pairwise(path):
        for s in np.linspace(0, 1, 30):
            q = start.copy()
            q[7:13] = a + (b - a) * s
            tilts.append(world.held_tilt("right", q))
    return tilts


def test_a_carried_object_is_kept_level(planner: MotionPlanner) -> None:
    world = planner.world
    world.robot.set_configuration(START)
    tip, _ = world.robot.body_pose("vx300s_right/gripper_link")
    world.set_obstacle("rod", Shape("box", (0.01, 0.01, 0.12), tip, np.eye(3)))
    world.attach("right", "rod", START)
    # forearm rolled over and the wrist turned back: the gripper ends as it started (the rod
    # upright), but the straight joint path between swings the rod over by ~17 deg
    goal = START.copy()
    goal[10] += 0.9 * np.pi
    goal[11] = -goal[11]
    goal[12] -= 0.9 * np.pi
    assert world.held_tilt("right", goal) < 0.03
    swung = planner.plan("right", START, goal)
    assert swung.reason == "direct" and max(held_tilts(world, START, swung.path)) > 0.25
    level = planner.plan("right", START, goal, max_held_tilt=0.15, time_limit=5.0)
    assert level.success, level.reason
    assert max(held_tilts(world, START, level.path)) <= 0.15 + CHECKED_STEP_TILT
    np.testing.assert_allclose(level.path[[0, -1]], [START[7:13], goal[7:13]])
    # a goal that itself tilts the rod more than the limit may be reached, tilting no further
    tilted = START.copy()
    tilted[11] += 0.4
    result = planner.plan("right", START, tilted, max_held_tilt=0.15, time_limit=5.0)
    bound = world.held_tilt("right", tilted) + 0.02
    assert (
        result.success and max(held_tilts(world, START, result.path)) <= bound + CHECKED_STEP_TILT
    )
    world.detach("right")


def test_a_goal_touching_the_other_arm_is_not_excused_by_endpoint_slack(
    planner: MotionPlanner,
) -> None:
    """Endpoint slack excuses a few millimetres of contact with a perceived object; an arm sent
    where the other arm is (a plan made with it elsewhere) must fail, so that the executive
    moves the other arm aside instead of driving into it."""
    reach = START.copy()
    reach[[1, 2, 8, 9]] = [0.3, 0.2, 0.3, 0.2]  # both grippers over the middle of the table
    assert planner.world.arms_touch(reach)
    start = reach.copy()
    start[0:6] = START[0:6]  # the right arm reaches over the middle; the left one is home
    assert not planner.world.arms_touch(start)
    result = planner.plan("left", start, reach, endpoint_slack=0.3)
    assert not result.success and result.reason == "goal touches the other arm"
    # with the right arm home the same goal is free
    home = START.copy()
    home[0:6] = reach[0:6]
    assert planner.plan("left", START, home, endpoint_slack=0.3, time_limit=5.0).success


def test_a_learned_skills_start_may_end_with_the_held_object_in_the_other_arms_fingers() -> None:
    """The handoff's demonstrated start (step 344 of the scripted handover): the taker's open
    fingers around the cube the giver holds. The collision model counts that as the arms
    touching, so a motion there is refused unless `held_contact_goal` excuses a contact of
    the held object alone; the arms' own links touching stays refused either way."""
    from svip.cell.bridge import CellBridge
    from svip.commands.eval_skill import reach_g_pre
    from svip.execution.cell import InProcessCell

    bridge = CellBridge(setup="id", seed=1005, on_limit="clip", task="handoff")
    try:
        bridge.reset("id", 1005)
        reach_g_pre(bridge, 344)
        scene, _ = InProcessCell(bridge, seed=1005).observe()
    finally:
        bridge.close()
    world = CollisionWorld(build_model(), padding=0.005)
    for name, obj in scene.objects.items():
        world.set_obstacle(name, obj.shape())
    goal = scene.q.copy()
    world.attach("right", "cube", goal)
    assert world.arms_touch(goal) and not world.links_touch(goal)
    start = goal.copy()
    start[0:6] = START[0:6]  # the taker at home, the giver at the handover
    planner = MotionPlanner(world)
    refused = planner.plan("left", start, goal, endpoint_slack=0.08, time_limit=5.0)
    assert not refused.success and refused.reason == "goal touches the other arm"
    excused = planner.plan(
        "left", start, goal, endpoint_slack=0.08, time_limit=10.0, held_contact_goal=True
    )
    assert excused.success, excused.reason
    assert np.allclose(excused.path[-1], goal[0:6]) and "to a goal in contact" in excused.reason
