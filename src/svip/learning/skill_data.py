"""The training data of a bimanual skill's learned models, from the demonstrations:

- q = <q_pre, q_eff> (N, 24) of the skill (SkillDataset.bimanual);
- tau_o with C_o: each pick's gripper poses and the object's cloud, both in the world frame,
  the poses resampled to the generator's horizon (first and last kept);
- the skill's joint trajectories from its start with the objects the arms hold, each on the
  arm the skill's holders name (validator data set);
- the policy's episodes: from T_pre's start (both objects held) to the episode's end, the
  joint positions before each recorded command, that command, and the objects' clouds as
  perception gives them from the last top-camera frame taken by then (10 Hz, held between).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from svip.bags import read_episode
from svip.bags.episode import Episode
from svip.cell.kinematics import Pose
from svip.collision import Shape
from svip.learning.policy_data import PolicyEpisode, resample_cloud
from svip.learning.validator_dataset import HeldObject, SkillTrajectory
from svip.perception.camera import Frame
from svip.perception.clouds import perceive
from svip.perception.settings import PerceptionConfig, load_perception_config
from svip.scene_graph.dataset import SkillDataset
from svip.scene_graph.decision_variables import BimanualVariables


@dataclass(frozen=True)
class TauData:
    clouds: np.ndarray  # (B, M, 3) world
    positions: np.ndarray  # (B, H, 3) world
    rotations: np.ndarray  # (B, H, 3, 3) world


def skill_samples(dataset: SkillDataset, skill: str) -> list[BimanualVariables]:
    samples = [b for b in dataset.bimanual if b.skill == skill]
    if not samples:
        have = sorted({b.skill for b in dataset.bimanual})
        raise ValueError(f"the skill dataset has no '{skill}' samples (skills: {have})")
    return samples


def q_data(dataset: SkillDataset, skill: str) -> np.ndarray:
    """(N, 24): q_pre (left 6, right 6) then q_eff (left 6, right 6) of each demonstration."""
    return np.stack([np.concatenate([b.q_pre, b.q_eff]) for b in skill_samples(dataset, skill)])


def resample_indices(length: int, horizon: int) -> np.ndarray:
    """horizon indices spread over 0..length-1, first and last included."""
    if length < 1 or horizon < 1:
        raise ValueError(f"cannot resample {length} poses to {horizon}")
    return np.round(np.linspace(0, length - 1, horizon)).astype(int)


def pose7_rotations(poses: np.ndarray) -> np.ndarray:
    """(K, 7) position + quaternion (w, x, y, z) -> rotations (K, 3, 3)."""
    return np.stack([Pose.from_quaternion(p[:3], p[3:7]).rotation for p in poses])


def tau_data(dataset: SkillDataset, obj: str, horizon: int) -> TauData:
    """The demonstrated picks of `obj`: clouds and gripper poses in the world frame."""
    picks = [p for p in dataset.picks if p.obj == obj]
    if not picks:
        have = sorted({p.obj for p in dataset.picks})
        raise ValueError(f"the skill dataset has no pick of '{obj}' (objects: {have})")
    points = min(len(p.cloud) for p in picks)
    clouds, positions, rotations = [], [], []
    for p in picks:
        idx = resample_indices(len(p.tau_world), horizon)
        clouds.append(p.cloud[:points])
        positions.append(p.tau_world[idx, :3])
        rotations.append(pose7_rotations(p.tau_world[idx]))
    return TauData(np.stack(clouds), np.stack(positions), np.stack(rotations))


def read_skill_episodes(demos: str | Path, samples: Sequence[BimanualVariables]) -> list[Episode]:
    """The recorded episode of each sample (bag folder demos/<demo name>)."""
    folder = Path(demos)
    out = []
    for b in samples:
        bag = folder / b.demo
        if not bag.is_dir():
            raise ValueError(f"demonstration '{b.demo}' of the skill dataset not found in {folder}")
        out.append(read_episode(bag))
    return out


def _yaw_rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def perceived_box(episode: Episode, obj: str, step: int) -> Shape:
    """The object's box as perception last measured it at or before `step`."""
    pos = episode.objects.get(obj)
    half = episode.object_half_extents.get(obj)
    yaw = episode.object_yaw.get(obj)
    if pos is None or half is None or yaw is None:
        raise ValueError(f"episode {episode.meta.seed}: no perceived box of '{obj}'")
    ok = np.all(np.isfinite(pos), 1) & np.all(np.isfinite(half), 1) & np.isfinite(yaw)
    seen = np.flatnonzero(ok[: step + 1])
    if not seen.size:
        raise ValueError(f"episode {episode.meta.seed}: '{obj}' not seen by step {step}")
    k = int(seen[-1])
    return Shape("box", tuple(float(h) for h in half[k]), pos[k].copy(), _yaw_rotation(yaw[k]))


def skill_trajectories(
    samples: Sequence[BimanualVariables],
    episodes: Sequence[Episode],
    holders: Mapping[str, str],
) -> list[SkillTrajectory]:
    """The joints from the skill's start (T_mid's first step, where q_pre is taken) to the
    episode's end, holding the skill's objects: their boxes as perceived at T_pre's start
    (held, before the arms come together and hide them), attached there, each to the arm the
    skill says holds it (skill.yaml `holders`, G_pre's grasps: `insert` peg right, socket
    left; `handoff` the cube right). The rule and its reason: a skill's objects and its arms
    are not paired one to one (the handoff has two arms and one object), and an arm that holds
    nothing at the start (the handoff's taker) carries nothing. A held object stays on its
    start arm to the end (after a handoff it rides on the giver's open gripper, beside the
    taker's fingers that close on it): the validator's data set attaches objects once."""
    out = []
    for b, e in zip(samples, episodes, strict=True):
        measured, start = b.t_pre[0], b.t_mid[0]
        if not measured <= start < e.num_steps:
            raise ValueError(f"{b.demo}: skill start {start} outside {measured}..{e.num_steps - 1}")
        unheld = [o for o in b.objects if o not in holders]
        if unheld:
            raise ValueError(
                f"{b.demo}: skill '{b.skill}' objects {unheld} have no arm in the skill's "
                f"holders {dict(holders)} (skill.yaml)"
            )
        arms = [holders[o] for o in b.objects]
        if len(set(arms)) != len(arms):
            raise ValueError(
                f"{b.demo}: skill '{b.skill}': an arm holds two objects {dict(holders)}; "
                "a gripper holds one object at a time"
            )
        held = tuple(HeldObject(holders[o], perceived_box(e, o, measured)) for o in b.objects)
        out.append(SkillTrajectory(e.qpos[start:], held, held_q=e.qpos[measured]))
    return out


def camera_frame(episode: Episode, index: int) -> Frame:
    cam = episode.camera
    depth = np.nan_to_num(cam.depth_m(index), nan=0.0)
    return Frame(depth, cam.labels[index].astype(np.uint8), cam.K, cam.T_world_cam,
                 float(cam.times[index]))  # fmt: skip


class HeldClouds:
    """Each object's latest non-empty cloud (what a policy gets when an object is hidden)."""

    def __init__(self, objects: Sequence[str]) -> None:
        self.objects = tuple(objects)
        self.last: dict[str, np.ndarray] = {}

    def update(self, clouds: dict[str, np.ndarray]) -> list[np.ndarray]:
        for o in self.objects:
            c = clouds.get(o)
            if c is not None and len(c):
                self.last[o] = np.asarray(c)
        return [self.last.get(o, np.zeros((0, 3))) for o in self.objects]


def prime_clouds(
    episode: Episode, index: int, objects: Sequence[str], perception: PerceptionConfig
) -> HeldClouds:
    """Clouds of each object from the latest frame before `index` that shows it (an object
    hidden at the segment's start keeps the cloud it had when last seen), else from the first
    frame after it that does (an object too small to survive perception's filters in the
    recorded, subsampled frames until it is lifted)."""
    held = HeldClouds(objects)
    later = range(index + 1, episode.camera.num_frames)
    for i in [*range(index - 1, -1, -1), *later]:
        if all(o in held.last for o in objects):
            break
        seen = perceive(camera_frame(episode, i), perception).object_clouds
        held.update({o: c for o, c in seen.items() if o not in held.last})
    return held


def policy_episode(
    episode: Episode,
    start: int,
    objects: Sequence[str],
    points: int,
    rng: np.random.Generator,
    perception: PerceptionConfig,
) -> PolicyEpisode:
    """Steps start..T-1: joints before the command (qpos of the previous step), the command,
    and the clouds of the last camera frame taken by then."""
    if episode.camera is None:
        raise ValueError(f"episode {episode.meta.seed}: no camera frames recorded")
    if not 1 <= start < episode.num_steps:
        raise ValueError(f"segment start {start} outside 1..{episode.num_steps - 1}")
    cam = episode.camera
    held = prime_clouds(episode, cam.index_at(float(episode.times[start - 1])), objects,
                        perception)  # fmt: skip
    frame_index = -1
    current: list[np.ndarray] = []
    proprio, actions, clouds = [], [], []
    for k in range(start, episode.num_steps):
        t_obs = float(episode.times[k - 1])
        index = cam.index_at(t_obs)
        if index != frame_index:
            frame_index = index
            current = held.update(perceive(camera_frame(episode, index), perception).object_clouds)
        if any(len(c) == 0 for c in current):
            raise ValueError(f"episode {episode.meta.seed}: an object never seen by step {k}")
        proprio.append(episode.qpos[k - 1])
        actions.append(episode.commands[k])
        clouds.append(np.stack([resample_cloud(c, points, rng) for c in current]))
    return PolicyEpisode(np.array(proprio), np.array(actions), np.array(clouds))


def policy_episodes(
    samples: Sequence[BimanualVariables],
    episodes: Sequence[Episode],
    objects: Sequence[str],
    points: int,
    seed: int = 0,
    perception: PerceptionConfig | None = None,
) -> list[PolicyEpisode]:
    rng = np.random.default_rng(seed)
    perception = perception or load_perception_config()
    return [
        policy_episode(e, b.t_pre[0], objects, points, rng, perception)
        for b, e in zip(samples, episodes, strict=True)
    ]


def mean_segment_start(samples: Sequence[BimanualVariables]) -> int:
    """The demonstrations' mean T_pre start step (rounded)."""
    return round(float(np.mean([b.t_pre[0] for b in samples])))
