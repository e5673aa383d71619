"""The dataset of whole demonstration episodes for the end-to-end baselines: every step from
the start pose to the end of the insertion (the recording's last step), each with

- proprio: the 14 joint positions before the step's command (the previous step's qpos),
- clouds: the perceived, segmented clouds of the objects (peg, socket) as the policy dataset
  makes them (svip.learning.skill_data.policy_episode: the recorded top-camera frames
  re-perceived at their 10 Hz, the last cloud held while an object is hidden, resampled to
  `points` per object),
- actions: the commanded 14-number action of the step.

Read from a `svip demos` folder (its index.json and one rosbag2 folder per episode). A missing
folder, index or bag, a failed or too-short episode, or one without camera frames is an error
that names the episode.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from svip.action_layout import ACTION_SIZE
from svip.bags import read_episode
from svip.bags.index import DatasetIndexError, read_index
from svip.learning.policy_data import PolicyEpisode, episodes_data_hash
from svip.learning.skill_data import policy_episode
from svip.perception.settings import PerceptionConfig, load_perception_config


class EpisodeDataError(ValueError):
    """A demonstration folder or episode the baselines cannot train on; names the episode."""


@dataclass(frozen=True)
class WholeEpisodes:
    """The episodes (steps start..T-1 each), their bag names and seeds."""

    episodes: tuple[PolicyEpisode, ...]
    names: tuple[str, ...]
    seeds: tuple[int, ...]
    objects: tuple[str, ...]
    start_step: int

    def __len__(self) -> int:
        return len(self.episodes)

    @property
    def steps(self) -> int:
        return int(sum(len(e) for e in self.episodes))

    def data_hash(self) -> str:
        return episodes_data_hash(self.episodes)

    def lengths(self) -> list[int]:
        return [len(e) for e in self.episodes]


def whole_episode(
    bag: str | Path,
    objects: Sequence[str],
    points: int,
    rng: np.random.Generator,
    start_step: int = 1,
    perception: PerceptionConfig | None = None,
) -> PolicyEpisode:
    """One recorded episode as a PolicyEpisode of steps start_step..T-1."""
    bag = Path(bag)
    if not bag.is_dir():
        raise EpisodeDataError(f"demonstration episode not found: {bag}")
    try:
        episode = read_episode(bag)
    except (ValueError, OSError, KeyError) as exc:
        raise EpisodeDataError(f"{bag}: not a readable episode bag ({exc})") from exc
    if not episode.meta.success:
        raise EpisodeDataError(f"{bag}: a failed demonstration (the baselines need successes)")
    if episode.num_steps <= start_step:
        raise EpisodeDataError(
            f"{bag}: {episode.num_steps} steps, needs more than the start step {start_step}"
        )
    if episode.commands.shape[1] != ACTION_SIZE or episode.qpos.shape[1] != ACTION_SIZE:
        raise EpisodeDataError(f"{bag}: expected {ACTION_SIZE} joints, got {episode.qpos.shape[1]}")
    try:
        return policy_episode(
            episode, start_step, objects, points, rng, perception or load_perception_config()
        )
    except ValueError as exc:
        raise EpisodeDataError(f"{bag}: {exc}") from exc


def read_whole_episodes(
    demos: str | Path,
    objects: Sequence[str],
    points: int,
    seed: int = 0,
    start_step: int = 1,
    limit: int | None = None,
    perception: PerceptionConfig | None = None,
    progress=None,
) -> WholeEpisodes:
    """Every episode of a `svip demos` folder (its index order; the first `limit` of them).
    Each episode's clouds are resampled with seed + the episode's seed."""
    folder = Path(demos)
    if not folder.is_dir():
        raise EpisodeDataError(f"no demonstrations folder {folder} (record them with `svip demos`)")
    try:
        entries = read_index(folder)
    except DatasetIndexError as exc:
        raise EpisodeDataError(f"{folder}: {exc}") from exc
    if limit is not None:
        entries = entries[: int(limit)]
    if not entries:
        raise EpisodeDataError(f"{folder}: the index lists no episodes")
    perception = perception or load_perception_config()
    episodes, names, seeds = [], [], []
    for entry in progress(entries) if progress else entries:
        if not entry.success:
            raise EpisodeDataError(f"{folder / entry.file}: a failed demonstration in the index")
        rng = np.random.default_rng(int(seed) + int(entry.seed))
        episodes.append(
            whole_episode(folder / entry.file, objects, points, rng, start_step, perception)
        )
        names.append(entry.file)
        seeds.append(int(entry.seed))
    return WholeEpisodes(tuple(episodes), tuple(names), tuple(seeds), tuple(objects), start_step)
