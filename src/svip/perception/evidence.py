"""Evidence kept across frames: a segmenter misses an object in a frame now and then, and its
masks err differently in every frame. `ObjectEvidence` takes one trial's perceptions in time
order and gives each with
- an object missed in this frame (no box) filled in from its last measurement, if that is at
  most max_age_s old (an object does not vanish between two frames);
- an object that rests on the table and has not moved (within still_m of its last
  measurements) measured by the median of its last `frames` measurements: centre, yaw and
  extents; the cloud of the latest measurement moved onto that centre.
- a measurement that cannot be of the object (its box's footprint off its model's by more
  than footprint_tolerance of each half-extent, footprint_floor_m at least) replaced by the
  object's last good measurement: moved with the gripper that carries it (its centre within
  carry_distance_m of that gripper's centre frame, by forward kinematics, when it was
  measured off the table; a resting object is carried by nothing: a gripper hovering over a
  socket before picking it, 9.5 cm from its centre, moved its stand-in down and up again, and
  the lifted socket was read as still on the table) if it is at most carry_max_age_s old, as
  it is if nothing carries it and it is at most max_age_s old. A segmenter's mask eroded by
  3 px leaves a dozen points of the 4 px peg, a box a few centimetres long where the model
  says 12 cm, and moved the perceived peg in the socket by centimetres in realistic frames.
  Without such a stand-in the measurement stands (an object never vanishes for being measured
  badly). A resting stand-in never replaces a measurement whose points stand higher than
  its own by still_m: the object left its rest (lifted), and the measurement stands;
Other held or moving objects keep this frame's measurement. The objects stood in for, and
those measured as they cannot be with nothing to stand in, are the perception's `unmeasured`:
what it gives of them is no measurement of this frame (a held socket's stand-in or a fragment
of its mask on the table is no sign that it fell).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from svip.perception.clouds import Perception
from svip.perception.models import ObjectModel, wrap_yaw


@dataclass(frozen=True)
class EvidenceParams:
    """The `evidence:` section of perception.yaml."""

    frames: int = 5
    still_m: float = 0.01
    max_age_s: float = 0.5
    # an observation takes up to this many more frames while an object seen before is missed
    # (the cell stands still while it is observed)
    extra_frames: int = 2
    # the first observation of a trial fuses this many frames, and takes up to
    # first_extra_frames more while an object the setup places is not seen yet
    first_frames: int = 3
    first_extra_frames: int = 0
    # a lifted object's measurement that cannot be of it is taken as missed (module doc)
    footprint_tolerance: float = 0.25
    footprint_floor_m: float = 0.004
    carry_distance_m: float = 0.1
    carry_max_age_s: float = 2.0

    def __post_init__(self) -> None:
        if (
            self.frames < 1
            or self.first_frames < 1
            or min(self.extra_frames, self.first_extra_frames) < 0
        ):
            raise ValueError(
                "evidence: frames and first_frames must be >= 1, "
                "extra_frames and first_extra_frames >= 0"
            )
        if not (self.still_m >= 0 and self.max_age_s >= 0):
            raise ValueError("evidence: still_m and max_age_s must be >= 0")
        gate = (self.footprint_tolerance, self.footprint_floor_m)
        if not (min(gate) > 0 and self.carry_distance_m >= 0 and self.carry_max_age_s >= 0):
            raise ValueError(
                "evidence: footprint_tolerance and footprint_floor_m must be > 0, "
                "carry_distance_m and carry_max_age_s >= 0"
            )

    @classmethod
    def from_mapping(cls, m: dict[str, Any]) -> EvidenceParams:
        names = {f.name: f.type for f in dataclasses.fields(cls)}
        unknown = sorted(set(m) - set(names))
        if unknown:
            raise ValueError(f"evidence: unknown keys {unknown} (known: {sorted(names)})")
        default = cls()
        return cls(**{k: type(getattr(default, k))(v) for k, v in m.items()})


@dataclass(frozen=True)
class Measurement:
    stamp: float
    centre: np.ndarray
    yaw: float
    half_extents: np.ndarray
    cloud: np.ndarray
    occlusion: float | None
    resting: bool
    carrier: str | None = None  # the gripper it was in when measured
    carrier_pose: Any = None  # that gripper's centre frame then (.position, .rotation)


def axis_median(yaws: list[float], reference: float) -> float:
    """The median of box-axis yaws (defined modulo pi), each taken nearest `reference`."""
    near = [reference + ((y - reference + math.pi / 2) % math.pi - math.pi / 2) for y in yaws]
    return wrap_yaw(float(np.median(near)))


class ObjectEvidence:
    """One trial's object measurements across frames (see the module doc). `models` (label key
    -> box model, perception.yaml's clouds.models) are what lifted objects are checked against;
    `rejected` counts, per object, the measurements replaced by a stand-in."""

    def __init__(
        self, params: EvidenceParams, models: dict[str, ObjectModel] | None = None
    ) -> None:
        self.params = params
        self.models = dict(models or {})
        self.history: dict[str, list[Measurement]] = {}
        self.rejected: dict[str, int] = {}

    def known(self) -> set[str]:
        return set(self.history)

    def missing(self, seen: Perception) -> set[str]:
        """Objects seen before that this frame has no box of."""
        return {n for n in self.history if seen.object_centres.get(n) is None}

    def update(self, seen: Perception, grippers: Mapping[str, Any] | None = None) -> Perception:
        """This frame's perception with the evidence of the earlier frames (a new object).
        `grippers`: each arm's gripper centre frame (.position (3,), .rotation (3, 3)) when the
        frame was taken, by forward kinematics; without them nothing is carried."""
        grippers = dict(grippers or {})
        out = dataclasses.replace(
            seen,
            object_clouds=dict(seen.object_clouds),
            object_centres=dict(seen.object_centres),
            object_yaw=dict(seen.object_yaw),
            object_half_extents=dict(seen.object_half_extents),
            object_occlusion=dict(seen.object_occlusion),
        )
        unmeasured = set()  # see Perception.unmeasured
        for name, centre in seen.object_centres.items():
            past = self.history.get(name, [])
            stand_in = self._stand_in(past, seen.stamp, grippers)
            if centre is None:
                if stand_in is not None:
                    self._put(out, name, stand_in)
                    unmeasured.add(name)
                continue
            now = Measurement(
                seen.stamp,
                np.asarray(centre, dtype=float),
                float(seen.object_yaw[name] or 0.0),
                np.asarray(seen.object_half_extents[name], dtype=float),
                np.asarray(seen.object_clouds[name], dtype=float),
                seen.object_occlusion.get(name),
                _rests(seen, name),
            )
            plausible = self._plausible(name, now)
            if (
                stand_in is not None
                and not plausible
                and not _left_its_rest(stand_in, now, self.params.still_m)
            ):
                self.rejected[name] = self.rejected.get(name, 0) + 1
                self._put(out, name, stand_in)
                unmeasured.add(name)
                continue
            if not plausible and stand_in is None:
                unmeasured.add(name)  # it stands, for nothing better is known of it
            if not now.resting:  # resting, it is on the table, whatever hovers over it
                now = _carried_by(now, grippers, self.params.carry_distance_m)
            still = [
                m
                for m in past
                if m.resting and np.linalg.norm(m.centre - now.centre) <= self.params.still_m
            ]
            kept = [*still, now][-self.params.frames :] if now.resting else [now]
            self.history[name] = kept
            if len(kept) > 1:
                self._put(out, name, fused(kept))
        out.unmeasured = frozenset(unmeasured)
        return out

    def _stand_in(
        self, past: list[Measurement], stamp: float, grippers: Mapping[str, Any]
    ) -> Measurement | None:
        """What stands for an object in a frame without a good measurement of it: its last
        good one carried by its gripper, or where it was (fused while it rests still); None
        when that is too old."""
        if not past:
            return None
        last = past[-1]
        age = stamp - last.stamp
        if last.carrier is not None and last.carrier in grippers:
            if age > self.params.carry_max_age_s + 1e-9:
                return None
            return _moved(last, last.carrier_pose, grippers[last.carrier], stamp)
        if age > self.params.max_age_s + 1e-9:
            return None
        return fused(past) if len(past) > 1 else last

    def _plausible(self, name: str, now: Measurement) -> bool:
        """Whether a measurement can be of the object (see the module doc)."""
        model = self.models.get(name)
        if model is not None:
            want = np.asarray(model.half_extents[:2], dtype=float)
            p = self.params
            allowed = np.maximum(p.footprint_tolerance * want, p.footprint_floor_m)
            if np.any(np.abs(now.half_extents[:2] - want) > allowed):
                return False
        return True

    @staticmethod
    def _put(out: Perception, name: str, m: Measurement) -> None:
        out.object_centres[name] = m.centre
        out.object_yaw[name] = m.yaw
        out.object_half_extents[name] = m.half_extents
        out.object_clouds[name] = m.cloud
        out.object_occlusion[name] = m.occlusion


def _carried_by(m: Measurement, grippers: Mapping[str, Any], distance_m: float) -> Measurement:
    """The measurement with the gripper it is in: the nearest gripper centre frame within
    distance_m of its centre (none: nothing carries it)."""
    near = [
        (float(np.linalg.norm(np.asarray(pose.position) - m.centre)), arm)
        for arm, pose in grippers.items()
    ]
    near = [(d, arm) for d, arm in near if d <= distance_m]
    if not near:
        return m
    arm = min(near)[1]
    return dataclasses.replace(m, carrier=arm, carrier_pose=grippers[arm])


def _moved(m: Measurement, then: Any, now: Any, stamp: float) -> Measurement:
    """The measurement moved rigidly as its gripper moved from `then` to `now`."""
    rotation = np.asarray(now.rotation) @ np.asarray(then.rotation).T
    shift = np.asarray(now.position) - rotation @ np.asarray(then.position)
    axis = rotation @ np.array([math.cos(m.yaw), math.sin(m.yaw), 0.0])
    return dataclasses.replace(
        m,
        centre=rotation @ m.centre + shift,
        yaw=wrap_yaw(math.atan2(axis[1], axis[0])),
        cloud=m.cloud @ rotation.T + shift,
    )


# the height percentile a measurement and a resting stand-in are compared by: above the
# stray lowest points (a mask bled onto a lower neighbour), below the points of a mask bled
# upward onto a gripper over the object
LIFT_PERCENTILE = 10.0


def _left_its_rest(stand_in: Measurement, now: Measurement, margin_m: float) -> bool:
    """Whether a resting stand-in (nothing carries it) is contradicted by the measurement it
    would replace: the measurement's points stand higher than the stand-in's by margin_m
    (their LIFT_PERCENTILE-th percentiles of height), so the object is no longer where it
    rested. A resting object's mask that eroded to its top face, or bled onto a gripper
    hovering over it, keeps its low points where they were; a lifted object's are all higher.
    Why: an object just picked, its mask cut to a stub by the closed fingers, fails the
    plausibility gate; stood in for by where it rested, the pick would be judged "still on the
    table after the lift" with the object up in the fingers. The stand-in may itself be a frame
    of the lift (an object halfway up, its box stood on the table by perception), so the
    measurement is compared with it, not with the table. Such a measurement stands (nothing
    better is known of it), and is kept as the object's evidence (docs/decisions.md, "A lifted
    object is not stood in for by where it rested")."""
    if stand_in.carrier is not None or not stand_in.resting:
        return False
    if not (len(now.cloud) and len(stand_in.cloud)):
        return False
    rise = np.percentile(now.cloud[:, 2], LIFT_PERCENTILE) - np.percentile(
        stand_in.cloud[:, 2], LIFT_PERCENTILE
    )
    return float(rise) > margin_m


def _rests(seen: Perception, name: str) -> bool:
    """Perception stood the object's box on the table plane (it rests there)."""
    if seen.table_height is None:
        return False
    bottom = float(seen.object_centres[name][2] - seen.object_half_extents[name][2])
    return abs(bottom - seen.table_height) < 1e-6


def fused(measurements: list[Measurement]) -> Measurement:
    """The median measurement of a still object; the latest cloud moved onto its centre."""
    latest = measurements[-1]
    centre = np.median([m.centre for m in measurements], axis=0)
    return Measurement(
        latest.stamp,
        centre,
        axis_median([m.yaw for m in measurements], latest.yaw),
        np.median([m.half_extents for m in measurements], axis=0),
        latest.cloud + (centre - latest.centre),
        latest.occlusion,
        True,
    )
