"""The perception configuration (`config/perception.yaml`) as typed settings."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from svip.cell.objects import ObjectRegistry, object_registry
from svip.config import config_loader, load_yaml, require
from svip.perception.camera import CameraSettings
from svip.perception.clouds import CloudParams
from svip.perception.evidence import EvidenceParams, ObjectEvidence
from svip.perception.labels import LabelPatterns
from svip.perception.noise import NoiseParams
from svip.perception.profiles import PerceptionProfile, TrialCamera, parse_profiles


@dataclass(frozen=True)
class PictureSettings:
    """Camera and size of pictures for people."""

    camera: str = "top"
    width: int = 640
    height: int = 480


@dataclass(frozen=True)
class PerceptionConfig:
    camera: CameraSettings
    cameras: tuple[str, ...]
    picture: PictureSettings
    labels: LabelPatterns
    cloud: CloudParams
    noise: NoiseParams
    profiles: dict[str, PerceptionProfile]
    evidence: EvidenceParams

    @classmethod
    def from_mapping(
        cls, m: dict[str, Any], objects: ObjectRegistry, where: str = "perception"
    ) -> PerceptionConfig:
        """From the mapping of perception.yaml and the declared objects (their labels,
        label patterns and models)."""
        camera = CameraSettings.from_mapping(require(m, "camera", where))
        picture = m.get("picture", {}) or {}
        return cls(
            camera=camera,
            cameras=tuple(str(c) for c in m.get("cameras", [camera.name])),
            picture=PictureSettings(
                camera=str(picture.get("camera", camera.name)),
                width=int(picture.get("width", 640)),
                height=int(picture.get("height", 480)),
            ),
            labels=LabelPatterns.from_mapping(require(m, "labels", where), objects),
            cloud=CloudParams.from_mapping(m.get("clouds", {}) or {}, objects),
            noise=NoiseParams.from_mapping(m.get("noise", {}) or {}),
            profiles=parse_profiles(require(m, "profiles", where)),
            evidence=EvidenceParams.from_mapping(m.get("evidence", {}) or {}),
        )

    def profile(self, name: str) -> PerceptionProfile:
        """The profile called `name`; a ValueError lists the known ones."""
        if name not in self.profiles:
            raise ValueError(
                f"unknown perception profile {name!r} (known: {', '.join(self.profiles)})"
            )
        return self.profiles[name]

    def object_evidence(self) -> ObjectEvidence:
        """A fresh trial's evidence across frames, lifted objects checked against the models."""
        return ObjectEvidence(self.evidence, dict(self.cloud.models))

    def trial_camera(
        self, profile: PerceptionProfile | None, seed: int, labels: Iterable[int] | None = None
    ) -> TrialCamera:
        """One trial's camera and segmenter under `profile` (None: `ideal`), drawn from seed.
        `labels`: the labels of the objects the scene can hold (the cell's task's), in the
        measured objects' order (None: every measured object). The segmenter draws its errors
        per object and frame, seen or not, so an object declared for another task (the
        handoff's cube) must not take draws from this one's: with it, the same seed's masks
        came out otherwise, and an insertion trial that had succeeded failed."""
        profile = profile or self.profile("ideal")
        objects = self.cloud.object_labels
        if labels is not None:
            wanted = {int(label) for label in labels}
            objects = tuple(label for label in objects if int(label) in wanted)
        return TrialCamera(profile, self.noise, objects, seed)

    def camera_at(self, width: int, height: int, name: str | None = None) -> CameraSettings:
        """The perception camera's settings at another resolution (or another camera)."""
        return CameraSettings(name or self.camera.name, width, height, self.camera.max_range_m)


@config_loader
def load_perception_config(
    name: str | Path = "perception.yaml", objects: ObjectRegistry | None = None
) -> PerceptionConfig:
    """perception.yaml with the declared objects (default: the project's objects.yaml)."""
    objects = objects if objects is not None else object_registry()
    return PerceptionConfig.from_mapping(load_yaml(name), objects, where=str(name))
