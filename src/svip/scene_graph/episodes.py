"""Observations of a recorded episode, as the robot had them: perceived object centres, boxes
and clouds (at the camera and cloud rates), and its own joints: gripper openings and gripper
centres p_H (with orientation) by forward kinematics of the recorded joint positions."""

from __future__ import annotations

import numpy as np

from svip.action_layout import gripper_values
from svip.bags.episode import Episode
from svip.cell.kinematics import gripper_poses
from svip.cell.objects import ObjectRegistry, object_registry
from svip.scene_graph.observation import Observation


def _cloud_steps(episode: Episode) -> dict[int, int]:
    """Step index -> cloud frame index, for the steps at which a cloud was recorded."""
    if episode.clouds is None:
        return {}
    steps = np.searchsorted(episode.times, episode.clouds.times - 1e-6)
    return {int(s): i for i, s in enumerate(steps) if s < episode.num_steps}


def observation_at(episode: Episode, k: int, cloud_frame: int | None = None) -> Observation:
    q = episode.qpos[k]
    centres, yaw, half, clouds = {}, {}, {}, {}
    for name, positions in episode.objects.items():
        if np.all(np.isfinite(positions[k])):
            centres[name] = positions[k]
            if name in episode.object_yaw and np.isfinite(episode.object_yaw[name][k]):
                yaw[name] = float(episode.object_yaw[name][k])
            if name in episode.object_half_extents:
                extents = episode.object_half_extents[name][k]
                if np.all(np.isfinite(extents)):
                    half[name] = extents
    if cloud_frame is not None and episode.clouds is not None:
        frames = episode.clouds
        clouds = clouds_by_object(frames.points[cloud_frame], frames.labels[cloud_frame])
    return observation_of_robot(float(episode.times[k]), q, centres, yaw, half, clouds)


def clouds_by_object(
    points: np.ndarray, labels: np.ndarray, objects: ObjectRegistry | None = None
) -> dict[str, np.ndarray]:
    """Each graspable object's points of a labelled cloud (objects without points left out),
    by the labels of the declared objects (default: the project's objects.yaml)."""
    objects = objects if objects is not None else object_registry()
    clouds = {}
    for name in objects.graspable():
        mine = points[labels == objects.label_of(name)]
        if len(mine):
            clouds[name] = mine
    return clouds


def observation_of_robot(
    time: float,
    q: np.ndarray,
    centres: dict[str, np.ndarray],
    yaw: dict[str, float],
    half: dict[str, np.ndarray],
    clouds: dict[str, np.ndarray],
) -> Observation:
    """The Observation of perceived objects at joints q: p_H and the gripper orientations by
    forward kinematics, openings from the gripper joints."""
    poses = gripper_poses(q)
    return Observation(
        time=time,
        object_centres=centres,
        gripper_centres={arm: p.position for arm, p in poses.items()},
        gripper_openings=gripper_values(q),
        joint_positions=q,
        object_clouds=clouds,
        object_yaw=yaw,
        object_half_extents=half,
        gripper_quats={arm: p.quaternion for arm, p in poses.items()},
    )


def observations_from_episode(episode: Episode) -> list[Observation]:
    """One Observation per recorded control step."""
    clouds = _cloud_steps(episode)
    return [observation_at(episode, k, clouds.get(k)) for k in range(episode.num_steps)]
