"""Synthetic insertion demonstrations as perception would report them (for the scene-graph tests).

Kinematic only, like ACT's scripted insertion: both grippers approach their objects, descend,
close, lift to meet near (0, 0.5, 0.15) at +-0.1 m, then move in to +-0.05 m (the insertion), and
hold still until the end (400 steps at 50 Hz). Objects follow their gripper once grasped.
Perception noise: centres, openings, yaw, box and cloud points jitter; clouds show the upward
faces and part of the sides (a top camera), with random drop-outs; some frames lose an object.
"""

from __future__ import annotations

import itertools

import numpy as np

from svip.scene_graph import Observation

DT = 0.02
STEPS = 400
MEET = np.array([0.0, 0.5, 0.15])
START = {"left": np.array([-0.317, 0.5, 0.295]), "right": np.array([0.317, 0.5, 0.295])}
HALF = {"peg": np.array([0.06, 0.01, 0.01]), "socket": np.array([0.06, 0.022, 0.022])}
HOLDER = {"left": "socket", "right": "peg"}
GRASPED_OPENING = 0.35  # the fingers stop on the object (0.32 on the recorded peg)


def _waypoints(arm: str, obj: np.ndarray) -> list[tuple[int, np.ndarray, float]]:
    side = -1.0 if arm == "left" else 1.0
    return [
        (0, START[arm], 0.0),
        (120, obj + np.array([0, 0, 0.08]), 1.0),
        (170, obj.copy(), 1.0),
        (220, obj.copy(), 0.0),
        (285, MEET + np.array([side * 0.10, 0, 0]), 0.0),
        (340, MEET + np.array([side * 0.05, 0, 0]), 0.0),
        (STEPS, MEET + np.array([side * 0.05, 0, 0]), 0.0),
    ]


def _interpolate(waypoints: list[tuple[int, np.ndarray, float]]) -> tuple[np.ndarray, np.ndarray]:
    pos, opening = np.zeros((STEPS, 3)), np.zeros(STEPS)
    for (t0, p0, g0), (t1, p1, g1) in itertools.pairwise(waypoints):
        for t in range(t0, min(t1, STEPS)):
            s = (t - t0) / (t1 - t0)
            pos[t] = (1 - s) * p0 + s * p1
            opening[t] = (1 - s) * g0 + s * g1
    return pos, opening


def _box_points(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local points of a box on a 3 mm grid: the top face, and the side and end faces."""
    step = 0.003
    xs = np.arange(-half[0], half[0] + 1e-9, step)
    ys = np.arange(-half[1], half[1] + 1e-9, step)
    zs = np.arange(-half[2], half[2] + 1e-9, step)
    top = np.array([[x, y, half[2]] for x in xs for y in ys])
    sides = [[x, s * half[1], z] for x in xs for z in zs for s in (-1, 1)]
    ends = [[s * half[0], y, z] for y in ys for z in zs for s in (-1, 1)]
    return top, np.array(sides + ends)


POINTS = {name: _box_points(half) for name, half in HALF.items()}


def _box_cloud(
    rng: np.random.Generator, name: str, centre: np.ndarray, noise: float, keep: float
) -> np.ndarray:
    """Top face densely, side faces sparsely (grazing view), noise, drop-outs."""
    top, sides = POINTS[name]
    pts = np.concatenate([top, sides[rng.random(len(sides)) < 0.3]])
    pts = pts[rng.random(len(pts)) < keep]
    return centre + pts + rng.normal(0.0, noise, pts.shape)


def _fake_joints(p: np.ndarray, side: float) -> np.ndarray:
    """Six smooth 'joint angles' from the gripper position (stand-in for IK)."""
    x, y, z = p
    return np.array(
        [
            side * np.arctan2(y - 0.5, 0.47 - side * x),
            -0.96 + 2 * z,
            1.16 - 1.5 * z,
            0.0,
            -0.3 + x,
            0.1 * y,
        ]
    )


def synthetic_demo(seed: int, noise: float = 1.0, steps: int = STEPS) -> list[Observation]:
    """One demonstration; `noise` scales every perception noise (0 = exact), `steps` truncates."""
    rng = np.random.default_rng(seed)
    objects = {
        "peg": np.array([rng.uniform(0.10, 0.20), rng.uniform(0.40, 0.60), HALF["peg"][2]]),
        "socket": np.array([rng.uniform(-0.20, -0.10), rng.uniform(0.40, 0.60), HALF["socket"][2]]),
    }
    grip, opening = {}, {}
    for arm, name in HOLDER.items():
        grip[arm], commanded = _interpolate(_waypoints(arm, objects[name]))
        opening[arm] = commanded.copy()
        closing = np.arange(STEPS) >= 170
        opening[arm][closing] = np.maximum(commanded[closing], GRASPED_OPENING)
    obj_path = {}
    for arm, name in HOLDER.items():
        path = np.repeat(objects[name][None], STEPS, axis=0)
        offset = grip[arm][220] - objects[name]
        path[220:] = grip[arm][220:] - offset
        obj_path[name] = path
    top_down = np.array([np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0])
    observations = []
    for t in range(min(steps, STEPS)):
        centres, clouds, yaw, halves = {}, {}, {}, {}
        for name, path in obj_path.items():
            if noise > 0 and rng.random() < 0.02:
                centres[name] = None  # lost for a frame
                continue
            centres[name] = path[t] + rng.normal(0.0, 0.002 * noise, 3)
            clouds[name] = _box_cloud(rng, name, path[t], 0.0015 * noise, 0.85)
            yaw[name] = rng.normal(0.0, 0.02 * noise)
            halves[name] = HALF[name] + rng.normal(0.0, 0.001 * noise, 3)
        joints = np.concatenate(
            [
                _fake_joints(grip["left"][t], -1.0),
                [opening["left"][t]],
                _fake_joints(grip["right"][t], 1.0),
                [opening["right"][t]],
            ]
        ) + rng.normal(0.0, 0.002 * noise, 14)
        observations.append(
            Observation(
                time=t * DT,
                object_centres=centres,
                gripper_centres={a: grip[a][t] + rng.normal(0.0, 0.002 * noise, 3) for a in grip},
                gripper_openings={
                    a: float(np.clip(opening[a][t] + rng.normal(0, 0.03 * noise), 0, 1))
                    for a in grip
                },
                joint_positions=joints,
                object_clouds=clouds,
                object_yaw=yaw,
                object_half_extents=halves,
                gripper_quats={a: top_down for a in grip},
            )
        )
    return observations
