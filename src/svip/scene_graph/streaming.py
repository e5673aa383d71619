"""Observations from streamed perception messages, as a live monitor receives them.

A robot streams its joint states every control step, and perception's object boxes and
segmented clouds at the camera rate, each on its own topic; messages of different topics may
arrive in any order. ObservationStream puts them back together the way a recorded episode is
read (svip.scene_graph.episodes): one Observation per joint state, in time order, with the
objects and the cloud stamped at or before it (within `tolerance_ns`) and after the previous
one. A joint state waits until objects stamped at or after it have arrived (perception runs
behind the joints), at most `max_wait_s` of wall time, so that each perception result lands
on its own step. Stamps are integer nanoseconds; a message with the stamp of the previous one
on its topic is a duplicate and dropped; joint stamps going backwards start a new timeline
(the consumer sees the time go back and resets its builder).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from svip.action_layout import ACTION_SIZE
from svip.bags.episode import ObjectSample
from svip.bags.ros_time import ns_to_seconds
from svip.scene_graph.episodes import clouds_by_object, observation_of_robot
from svip.scene_graph.observation import Observation


def observation_from_perception(
    time: float,
    q: np.ndarray,
    objects: Mapping[str, ObjectSample],
    cloud: tuple[np.ndarray, np.ndarray] | None = None,
) -> Observation:
    """One Observation from perception output and the joints (p_H by forward kinematics).

    An object counts as seen where its centre is finite; its yaw and box where they are finite.
    The cloud (points (N, 3), labels (N,)) gives each object the points with its label.
    """
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.shape != (ACTION_SIZE,):
        raise ValueError(f"joint positions: expected {ACTION_SIZE} numbers, got {q.size}")
    centres, yaw, half, clouds = {}, {}, {}, {}
    for name, sample in objects.items():
        centre = np.asarray(sample.position, dtype=float)
        if not np.all(np.isfinite(centre)):
            continue
        centres[name] = centre
        if sample.yaw is not None and np.isfinite(sample.yaw):
            yaw[name] = float(sample.yaw)
        if sample.half_extents is not None and np.all(np.isfinite(sample.half_extents)):
            half[name] = np.asarray(sample.half_extents, dtype=float)
    if cloud is not None:
        clouds = clouds_by_object(*cloud)
    return observation_of_robot(float(time), q, centres, yaw, half, clouds)


@dataclass
class StreamCounts:
    """What a stream has taken in and given out."""

    joint_states: int = 0
    objects: int = 0
    clouds: int = 0
    duplicates: int = 0
    observations: int = 0
    timelines: int = 0  # times the joint stamps went backwards


class ObservationStream:
    """Joint states, objects and clouds in (any cross-topic order) -> Observations in order."""

    def __init__(
        self,
        wait_for_objects: bool = True,
        max_wait_s: float = 1.0,
        tolerance_ns: int = 1000,
        max_pending: int = 500,
    ) -> None:
        if not np.isfinite(max_wait_s) or max_wait_s < 0:
            raise ValueError(f"max_wait_s must be finite and >= 0, got {max_wait_s}")
        if max_pending < 1:
            raise ValueError(f"max_pending must be >= 1, got {max_pending}")
        self.wait_for_objects = wait_for_objects
        self.max_wait_s = float(max_wait_s)
        self.tolerance_ns = int(tolerance_ns)
        self.max_pending = int(max_pending)
        self.counts = StreamCounts()
        self.last_joint_ns: int | None = None
        self.last_objects_ns: int | None = None
        self.last_cloud_ns: int | None = None
        self.last_observation_ns: int | None = None
        self._joints: deque[tuple[int, np.ndarray, float]] = deque()
        self._objects: list[tuple[int, dict[str, ObjectSample]]] = []
        self._clouds: list[tuple[int, tuple[np.ndarray, np.ndarray]]] = []

    # -- input ------------------------------------------------------------------------------
    def add_joints(self, stamp_ns: int, q: np.ndarray, now: float) -> list[Observation]:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (ACTION_SIZE,) or not np.all(np.isfinite(q)):
            raise ValueError(f"joint positions: expected {ACTION_SIZE} finite numbers, got {q}")
        if stamp_ns == self.last_joint_ns:
            self.counts.duplicates += 1
            return self.flush(now)
        out: list[Observation] = []
        if self.last_joint_ns is not None and stamp_ns < self.last_joint_ns:
            out += self._release(now, force=True)  # the old timeline ends here
            self._drop_pending_after(stamp_ns)
            if self.last_objects_ns is not None and self.last_objects_ns > stamp_ns:
                self.last_objects_ns = None  # wait for objects of the new timeline
            self.counts.timelines += 1
        self.last_joint_ns = stamp_ns
        self.counts.joint_states += 1
        self._joints.append((stamp_ns, q, now))
        return out + self._release(now)

    def add_objects(
        self, stamp_ns: int, objects: Mapping[str, ObjectSample], now: float
    ) -> list[Observation]:
        if stamp_ns == self.last_objects_ns:
            self.counts.duplicates += 1
            return self.flush(now)
        self.last_objects_ns = stamp_ns
        self.counts.objects += 1
        self._objects.append((stamp_ns, dict(objects)))
        del self._objects[: -self.max_pending]
        return self._release(now)

    def add_cloud(
        self, stamp_ns: int, points: np.ndarray, labels: np.ndarray, now: float
    ) -> list[Observation]:
        points = np.asarray(points, dtype=float)
        labels = np.asarray(labels).reshape(-1)
        if points.ndim != 2 or points.shape[1] != 3 or len(labels) != len(points):
            raise ValueError(
                f"cloud: expected (N, 3) points and N labels, got {points.shape}, {labels.shape}"
            )
        if stamp_ns == self.last_cloud_ns:
            self.counts.duplicates += 1
            return self.flush(now)
        self.last_cloud_ns = stamp_ns
        self.counts.clouds += 1
        self._clouds.append((stamp_ns, (points, labels)))
        del self._clouds[: -self.max_pending]
        return self._release(now)

    def flush(self, now: float) -> list[Observation]:
        """Observations whose joint state has waited long enough (call it now and then)."""
        return self._release(now)

    @property
    def waiting(self) -> int:
        """Joint states not yet turned into observations."""
        return len(self._joints)

    # -- assembly ---------------------------------------------------------------------------
    def _ready(self, stamp_ns: int, arrived: float, now: float) -> bool:
        if not self.wait_for_objects or len(self._joints) > self.max_pending:
            return True
        mark = self.last_objects_ns
        if mark is not None and mark + self.tolerance_ns >= stamp_ns:
            return True
        return now - arrived >= self.max_wait_s

    def _release(self, now: float, force: bool = False) -> list[Observation]:
        out = []
        while self._joints:
            stamp_ns, q, arrived = self._joints[0]
            if not force and not self._ready(stamp_ns, arrived, now):
                break
            self._joints.popleft()
            out.append(self._observe(stamp_ns, q))
        return out

    def _take(self, pending: list, stamp_ns: int):
        """The latest pending item stamped at or before stamp_ns (those are used up)."""
        due = [item for item in pending if item[0] <= stamp_ns + self.tolerance_ns]
        if not due:
            return None
        pending[:] = [item for item in pending if item[0] > stamp_ns + self.tolerance_ns]
        return due[-1][1]

    def _observe(self, stamp_ns: int, q: np.ndarray) -> Observation:
        objects = self._take(self._objects, stamp_ns) or {}
        cloud = self._take(self._clouds, stamp_ns)
        self.counts.observations += 1
        self.last_observation_ns = stamp_ns
        return observation_from_perception(ns_to_seconds(stamp_ns), q, objects, cloud)

    def _drop_pending_after(self, stamp_ns: int) -> None:
        limit = stamp_ns + self.tolerance_ns
        self._objects = [item for item in self._objects if item[0] <= limit]
        self._clouds = [item for item in self._clouds if item[0] <= limit]
