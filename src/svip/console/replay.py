"""A recorded episode (a bag `svip demos` writes) as the console replays it: at any time of the
episode, what the robot had then (the joints, the perceived objects and grippers, the latest
cloud) and the scene graph it built, with the index of its event graph in G(D) (the picture
`svip graph` draws, one panel per contact-mode change)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from svip.action_layout import ACTION_SIZE
from svip.bags import read_episode
from svip.bags.episode import Episode, ObjectSample
from svip.scene_graph.episodes import observations_from_episode
from svip.scene_graph.graph import SceneGraph
from svip.scene_graph.sequence import GraphSequence, build_sequence


@dataclass(frozen=True)
class ReplayFrame:
    """The episode at one time: step index, time, joints (14), objects, gripper centres, the
    latest cloud (points, labels; None before the first), the scene graph and its event."""

    step: int
    time: float
    joints: np.ndarray
    objects: dict[str, ObjectSample]
    grippers: dict[str, np.ndarray]
    cloud: tuple[np.ndarray, np.ndarray] | None
    graph: SceneGraph
    event: int


class EpisodeReplay:
    """Offers an episode's frames by time (`at`), its duration, and its event graphs."""

    def __init__(self, episode: Episode, name: str) -> None:
        self.episode, self.name = episode, name
        if len(episode.joint_names) != ACTION_SIZE:
            raise ValueError(
                f"{name}: {len(episode.joint_names)} joints, expected the {ACTION_SIZE} of the "
                "cell's layout"
            )
        self.sequence: GraphSequence = build_sequence(observations_from_episode(episode))
        self._event_starts = np.array([e.index for e in self.sequence.events])
        # perception sees an object at the camera's rate: between frames it is where last seen
        self._seen = {n: _last_seen(p) for n, p in episode.objects.items()}

    @classmethod
    def open(cls, bag: str | Path) -> EpisodeReplay:
        """The replay of a bag (a BagError names what keeps it from being read)."""
        path = Path(bag)
        return cls(read_episode(path), path.stem if path.is_file() else path.name)

    @property
    def start(self) -> float:
        return float(self.episode.times[0])

    @property
    def end(self) -> float:
        return float(self.episode.times[-1])

    @property
    def step_s(self) -> float:
        """The recorded control period (the slider's step)."""
        times = self.episode.times
        return float(np.median(np.diff(times))) if len(times) > 1 else 1.0

    def at(self, t: float) -> ReplayFrame:
        """The episode at time t (clamped into it): its latest step at or before t."""
        ep = self.episode
        k = int(np.clip(np.searchsorted(ep.times, t + 1e-9, side="right") - 1, 0, ep.num_steps - 1))
        objects = {}
        for name, positions in ep.objects.items():
            j = int(self._seen[name][k])
            if j < 0:
                continue
            half = ep.object_half_extents.get(name)
            yaw = ep.object_yaw.get(name)
            objects[name] = ObjectSample(
                positions[j],
                half[j] if half is not None and np.all(np.isfinite(half[j])) else None,
                float(yaw[j]) if yaw is not None and np.isfinite(yaw[j]) else None,
            )
        grippers = {n: p[k] for n, p in ep.grippers.items() if np.all(np.isfinite(p[k]))}
        cloud = None
        if ep.clouds is not None and ep.clouds.num_frames:
            i = int(np.searchsorted(ep.clouds.times, ep.times[k] + 1e-9, side="right")) - 1
            if i >= 0:
                cloud = (ep.clouds.points[i], ep.clouds.labels[i])
        event = int(np.searchsorted(self._event_starts, k, side="right")) - 1
        return ReplayFrame(
            k, float(ep.times[k]), ep.qpos[k], objects, grippers, cloud,
            self.sequence.frames[k], max(event, 0),
        )  # fmt: skip


def _last_seen(positions: np.ndarray) -> np.ndarray:
    """Per step, the latest step at or before it with a finite position (-1: none yet)."""
    seen = np.where(np.all(np.isfinite(positions), axis=1), np.arange(len(positions)), -1)
    return np.maximum.accumulate(seen)
