"""The same seed plans the same motions: twice in one process (whatever was planned before),
and in two processes, one of them on a machine kept busy. A motion's work is fixed by counts
(a budget of collision checks, a fixed simplification), and OMPL is seeded per motion from its
query; before, a motion was bounded by seconds and OMPL seeded once per process, so the second
motion in a process drew other samples, and a loaded machine simplified less.

Run as a script, this file prints the motions as JSON (the other processes' side)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from svip.cell.scene import build_model
from svip.collision import CollisionWorld, Shape
from svip.planning.motion import MotionPlanner
from svip.planning.streams import StreamSettings

START = np.array([0, -0.96, 1.16, 0, -0.3, 0, 1, 0, -0.96, 1.16, 0, -0.3, 0, 1.0])
SEED = 7


def _gripper(world: CollisionWorld, arm: str, q: np.ndarray) -> np.ndarray:
    world.robot.set_configuration(q)
    return world.robot.data.site(f"vx300s_{arm}/gripper_centre").xpos.copy()


def plan_motions() -> list[list[list[float]]]:
    """Both arms swung past a ball in the way (neither motion is direct: each is searched and
    simplified), planned by a new planner of SEED with the streams' budget, as a planning call
    plans them."""
    world = CollisionWorld(build_model())
    goal = START.copy()
    goal[[0, 7]] = 0.9, -0.9
    for arm in ("left", "right"):
        middle = (_gripper(world, arm, START) + _gripper(world, arm, goal)) / 2
        world.set_obstacle(f"ball_{arm}", Shape("sphere", (0.04,), middle, np.eye(3)))
    planner = MotionPlanner(world, seed=SEED)
    checks = StreamSettings.load().motion_checks
    paths = []
    for arm in ("left", "right"):
        # the time limit only a safety net: far more than the work takes on a busy machine
        result = planner.plan(arm, START, goal, time_limit=120.0, checks=checks)
        assert result.success and result.reason == "planned", result.reason
        paths.append(result.path.tolist())
    return paths


def _in_another_process() -> list[list[list[float]]]:
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    out = subprocess.run(
        [sys.executable, str(Path(__file__).resolve())],
        capture_output=True,
        text=True,
        check=True,
        env=env,
        timeout=120,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_same_seed_plans_the_same_motions_in_one_process_and_in_two() -> None:
    first = plan_motions()
    assert plan_motions() == first  # the process's OMPL has drawn samples since: no matter
    busy = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"])
        for _ in range(max(2, os.cpu_count() or 2))
    ]
    try:
        loaded = _in_another_process()
    finally:
        for process in busy:
            process.kill()
            process.wait()
    assert loaded == first
    assert _in_another_process() == first


def test_a_motion_s_search_ends_at_its_budget_of_checks() -> None:
    """Work, not time: the search stops once that many configurations were checked (the
    iteration under way finishes), whatever the time limit left."""
    world = CollisionWorld(build_model())
    goal = START.copy()
    goal[0] = 0.9
    middle = (_gripper(world, "left", START) + _gripper(world, "left", goal)) / 2
    world.set_obstacle("ball", Shape("sphere", (0.04,), middle, np.eye(3)))
    planner = MotionPlanner(world, seed=SEED)
    result = planner.plan("left", START, goal, time_limit=120.0, checks=50)
    assert not result.success and result.timed_out
    assert result.reason == "no path within 50 checks"
    assert 50 <= result.checks < 500, result.checks
    again = planner.plan("left", START, goal, time_limit=120.0, checks=50)
    assert again.checks == result.checks


if __name__ == "__main__":
    print(json.dumps(plan_motions()))
