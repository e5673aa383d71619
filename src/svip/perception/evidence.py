"""Evidence kept across frames: a segmenter misses an object in a frame now and then, and its
masks err differently in every frame. `ObjectEvidence` takes one trial's perceptions in time
order and gives each with
- an object missed in this frame (no box) filled in from its last measurement, if that is at
  most max_age_s old (an object does not vanish between two frames);
- an object that rests on the table and has not moved (within still_m of its last
  measurements) measured by the median of its last `frames` measurements: centre, yaw and
  extents; the cloud of the latest measurement moved onto that centre.
Held or moving objects keep this frame's measurement.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from svip.perception.clouds import Perception


@dataclass(frozen=True)
class EvidenceParams:
    """The `evidence:` section of perception.yaml."""

    frames: int = 5
    still_m: float = 0.01
    max_age_s: float = 0.5
    # an observation takes up to this many more frames while an object seen before is missed
    # (the cell stands still while it is observed)
    extra_frames: int = 2
    # the first observation of a trial fuses this many frames
    first_frames: int = 3

    def __post_init__(self) -> None:
        if self.frames < 1 or self.first_frames < 1 or self.extra_frames < 0:
            raise ValueError("evidence: frames and first_frames must be >= 1, extra_frames >= 0")
        if not (self.still_m >= 0 and self.max_age_s >= 0):
            raise ValueError("evidence: still_m and max_age_s must be >= 0")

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


def axis_median(yaws: list[float], reference: float) -> float:
    """The median of box-axis yaws (defined modulo pi), each taken nearest `reference`."""
    near = [reference + ((y - reference + math.pi / 2) % math.pi - math.pi / 2) for y in yaws]
    yaw = float(np.median(near))
    yaw = (yaw + math.pi / 2) % math.pi - math.pi / 2
    return yaw + math.pi if yaw <= -math.pi / 2 else yaw


class ObjectEvidence:
    """One trial's object measurements across frames (see the module doc)."""

    def __init__(self, params: EvidenceParams) -> None:
        self.params = params
        self.history: dict[str, list[Measurement]] = {}

    def known(self) -> set[str]:
        return set(self.history)

    def missing(self, seen: Perception) -> set[str]:
        """Objects seen before that this frame has no box of."""
        return {n for n in self.history if seen.object_centres.get(n) is None}

    def update(self, seen: Perception) -> Perception:
        """This frame's perception with the evidence of the earlier frames (a new object)."""
        out = dataclasses.replace(
            seen,
            object_clouds=dict(seen.object_clouds),
            object_centres=dict(seen.object_centres),
            object_yaw=dict(seen.object_yaw),
            object_half_extents=dict(seen.object_half_extents),
            object_occlusion=dict(seen.object_occlusion),
        )
        for name, centre in seen.object_centres.items():
            past = self.history.get(name, [])
            if centre is None:
                if past and seen.stamp - past[-1].stamp <= self.params.max_age_s + 1e-9:
                    self._put(out, name, past[-1])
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
            still = [
                m
                for m in past
                if m.resting and np.linalg.norm(m.centre - now.centre) <= self.params.still_m
            ]
            kept = [*still, now][-self.params.frames :] if now.resting else [now]
            self.history[name] = kept
            if len(kept) > 1:
                self._put(out, name, fused(kept))
        return out

    @staticmethod
    def _put(out: Perception, name: str, m: Measurement) -> None:
        out.object_centres[name] = m.centre
        out.object_yaw[name] = m.yaw
        out.object_half_extents[name] = m.half_extents
        out.object_clouds[name] = m.cloud
        out.object_occlusion[name] = m.occlusion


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
