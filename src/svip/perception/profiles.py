"""Perception profiles: the camera and segmenter as the robot gets them (`profiles:` of
perception.yaml).

`ideal` is the renderer's output as it is. `realistic` is what the real cell gives
(PROTOCOL.md, "Realistic perception"):
- depth noise: the RealSense model of `svip.perception.noise`;
- segmentation errors as a video segmenter makes them: each object's mask eroded or dilated by
  a few pixels, drawn per frame (its label bleeds onto the gripper, table or arm pixels at its
  border, or theirs onto it), and an object missed now and then in a whole frame;
- extrinsics off: the image is taken by the true camera (the MJCF's) while perception
  back-projects with the pose the robot holds from calibration, a few millimetres and a
  fraction of a degree off, drawn once per trial;
- latency: the frame the robot gets was taken `latency_s` ago.

`TrialCamera` is one trial's camera and segmenter: made from a profile and the trial's seed,
it turns true frames into delivered ones, reproducibly.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.ndimage import binary_dilation, binary_erosion, distance_transform_edt
from scipy.spatial.transform import Rotation

from svip.perception.camera import Frame
from svip.perception.labels import Label
from svip.perception.noise import NoiseParams, add_depth_noise

PROFILE_NAMES = ("ideal", "realistic")

# A square structuring element: a ring of r pixels is r pixels wide in every direction.
_SQUARE = np.ones((3, 3), dtype=bool)


def _known_keys(section: str, mapping: Any, names: Iterable[str]) -> dict[str, Any]:
    """The mapping itself; a ValueError names the section and any unknown key."""
    if not isinstance(mapping, dict):
        raise ValueError(f"{section}: expected a mapping, got {type(mapping).__name__}")
    unknown = sorted(set(mapping) - set(names))
    if unknown:
        raise ValueError(f"{section}: unknown keys {unknown} (known: {sorted(names)})")
    return mapping


@dataclass(frozen=True)
class SegmentationErrors:
    """How the segmenter errs on each object's mask, drawn per frame and object."""

    # The mask is eroded or dilated (even odds) by a ring of this many pixels (inclusive).
    ring_px: tuple[int, int] = (1, 3)
    # Probability that an object is missed in a frame (its pixels labelled background).
    miss_prob: float = 0.03

    def __post_init__(self) -> None:
        lo, hi = self.ring_px
        if not 0 <= lo <= hi:
            raise ValueError(
                f"segmentation.ring_px must be [min, max] with 0 <= min <= max, "
                f"got {list(self.ring_px)}"
            )
        if not 0.0 <= self.miss_prob <= 1.0:
            raise ValueError(f"segmentation.miss_prob must be in [0, 1], got {self.miss_prob}")

    @classmethod
    def from_mapping(cls, m: Any, where: str) -> SegmentationErrors:
        m = _known_keys(where, m, ("ring_px", "miss_prob"))
        default = cls()
        ring = m.get("ring_px", list(default.ring_px))
        if not isinstance(ring, list | tuple) or len(ring) != 2:
            raise ValueError(f"{where}.ring_px: expected [min, max] pixels, got {ring!r}")
        return cls(
            ring_px=(int(ring[0]), int(ring[1])),
            miss_prob=float(m.get("miss_prob", default.miss_prob)),
        )


@dataclass(frozen=True)
class ExtrinsicsError:
    """How far the calibrated camera pose is off the true one (drawn once per trial): a shift
    of up to max_translation_m and a turn of up to max_rotation_deg about a random axis
    through the camera."""

    max_translation_m: float = 0.003
    max_rotation_deg: float = 0.3

    def __post_init__(self) -> None:
        for name in ("max_translation_m", "max_rotation_deg"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"extrinsics.{name} must be >= 0, got {getattr(self, name)}")

    @classmethod
    def from_mapping(cls, m: Any, where: str) -> ExtrinsicsError:
        m = _known_keys(where, m, ("max_translation_m", "max_rotation_deg"))
        return cls(**{k: float(v) for k, v in m.items()})


@dataclass(frozen=True)
class PerceptionProfile:
    """What perception gets: depth noise on or off, segmentation errors, the calibration
    error of the camera pose and the frames' latency (None: that error is absent)."""

    name: str
    depth_noise: bool = False
    segmentation: SegmentationErrors | None = None
    extrinsics: ExtrinsicsError | None = None
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        if not self.latency_s >= 0:
            raise ValueError(f"profile {self.name!r}: latency_s must be >= 0, got {self.latency_s}")

    @classmethod
    def from_mapping(cls, name: str, m: Any) -> PerceptionProfile:
        where = f"profiles.{name}"
        fields = [f.name for f in dataclasses.fields(cls) if f.name != "name"]
        m = _known_keys(where, m, fields)
        depth_noise = m.get("depth_noise", False)
        if not isinstance(depth_noise, bool):
            raise ValueError(f"{where}.depth_noise: expected true or false, got {depth_noise!r}")
        seg, ext = m.get("segmentation"), m.get("extrinsics")
        return cls(
            name=name,
            depth_noise=depth_noise,
            segmentation=None
            if seg is None
            else SegmentationErrors.from_mapping(seg, f"{where}.segmentation"),
            extrinsics=None
            if ext is None
            else ExtrinsicsError.from_mapping(ext, f"{where}.extrinsics"),
            latency_s=float(m.get("latency_s", 0.0)),
        )


def parse_profiles(m: Any) -> dict[str, PerceptionProfile]:
    """The `profiles:` section: every name of PROFILE_NAMES, each a PerceptionProfile."""
    m = _known_keys("profiles", m or {}, PROFILE_NAMES)
    missing = [n for n in PROFILE_NAMES if n not in m]
    if missing:
        raise ValueError(f"profiles: missing {missing} (needed: {list(PROFILE_NAMES)})")
    return {name: PerceptionProfile.from_mapping(name, m[name] or {}) for name in PROFILE_NAMES}


def extrinsics_offset(error: ExtrinsicsError, rng: np.random.Generator) -> np.ndarray:
    """A 4x4 offset D in the camera's optical frame (calibrated = true @ D): a shift of
    uniform length up to the maximum in a uniform direction, and a turn of uniform angle up to
    the maximum about a uniform axis."""
    direction = rng.standard_normal(3)
    direction /= np.linalg.norm(direction)
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    D = np.eye(4)
    D[:3, 3] = direction * rng.uniform(0.0, error.max_translation_m)
    angle = math.radians(rng.uniform(0.0, error.max_rotation_deg))
    D[:3, :3] = Rotation.from_rotvec(axis * angle).as_matrix()
    return D


def grow_mask(mask: np.ndarray, ring_px: int) -> np.ndarray:
    """The mask dilated by a ring of ring_px pixels (square neighbourhood)."""
    if ring_px <= 0:
        return mask.copy()
    return binary_dilation(mask, structure=_SQUARE, iterations=ring_px)


def shrink_mask(mask: np.ndarray, ring_px: int) -> np.ndarray:
    """The mask eroded by a ring of ring_px pixels (square neighbourhood; the image border
    does not erode it)."""
    if ring_px <= 0:
        return mask.copy()
    return binary_erosion(mask, structure=_SQUARE, iterations=ring_px, border_value=1)


def segmentation_errors(
    labels: np.ndarray,
    objects: Iterable[int],
    errors: SegmentationErrors,
    rng: np.random.Generator,
) -> np.ndarray:
    """The label image as the erring segmenter gives it. Each object seen in `labels` is
    missed (all its pixels background) with miss_prob; else its mask is dilated (its label
    takes the non-object pixels of the ring around it: gripper, table, arm) or eroded (each
    pixel of its border ring takes the label of the nearest pixel outside it), by a ring drawn
    in ring_px. Objects are taken in the order given; every draw comes from `rng`."""
    labels = np.asarray(labels)
    objects = [int(o) for o in objects]
    out = labels.copy()
    is_object = np.isin(labels, [int(o) for o in objects])
    lo, hi = errors.ring_px
    for obj in objects:
        mask = labels == obj
        # one draw of each kind per object and frame, seen or not, so that the stream of draws
        # does not depend on what is in view
        missed = rng.random() < errors.miss_prob
        ring = int(rng.integers(lo, hi + 1))
        dilate = rng.random() < 0.5
        if not mask.any():
            continue
        if missed:
            out[mask] = Label.BACKGROUND
        elif dilate:
            out[grow_mask(mask, ring) & ~is_object] = obj
        else:
            border = mask & ~shrink_mask(mask, ring)
            _, (rows, cols) = distance_transform_edt(mask, return_indices=True)
            out[border] = labels[rows[border], cols[border]]
    return out


class TrialCamera:
    """One trial's camera and segmenter under a profile: frames come `latency_s` late, with
    depth noise, segmentation errors and the calibrated (not the true) camera pose, all drawn
    from `seed` (the extrinsics once, the rest per frame)."""

    def __init__(
        self,
        profile: PerceptionProfile,
        noise: NoiseParams,
        objects: Iterable[int],
        seed: int,
    ) -> None:
        self.profile = profile
        self.noise = noise
        self.objects = tuple(int(o) for o in objects)  # the objects' labels
        self.seed = int(seed)
        # separate streams: the calibration error of a seed is the same however many frames
        # a trial takes
        calibration, self.rng = (
            np.random.default_rng(s) for s in np.random.SeedSequence(self.seed).spawn(2)
        )
        self.extrinsics_offset = (
            np.eye(4)
            if profile.extrinsics is None
            else extrinsics_offset(profile.extrinsics, calibration)
        )

    @property
    def latency_s(self) -> float:
        return self.profile.latency_s

    def deliver(self, frame: Frame) -> Frame:
        """The frame as the robot gets it from a true frame (taken latency_s ago)."""
        p = self.profile
        depth = add_depth_noise(frame.depth, self.noise, self.rng) if p.depth_noise else frame.depth
        labels = (
            frame.labels
            if p.segmentation is None
            else segmentation_errors(frame.labels, self.objects, p.segmentation, self.rng)
        )
        pose = np.asarray(frame.T_world_cam, dtype=float) @ self.extrinsics_offset
        return dataclasses.replace(frame, depth=depth, labels=labels, T_world_cam=pose)

    def capture(self, take: Callable[[float], Frame]) -> Frame:
        """A delivered frame from `take(age_s)`, the true frame of the scene age_s ago."""
        return self.deliver(take(self.latency_s))
