"""Recording settings (config/recording.yaml) as a typed dataclass."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from svip.config import ConfigError, config_loader, load_yaml, require

CONFIG_FILE = "recording.yaml"
TOPIC_KEYS = (
    "clock",
    "joint_states",
    "command",
    "reward",
    "objects",
    "grippers",
    "depth",
    "labels",
    "camera_info",
    "tf_static",
    "cloud",
)
LABEL_ENCODINGS = {"mono8": 255, "16UC1": 65535}
COMPRESSIONS = ("zstd", "none")


@dataclass(frozen=True)
class RecordingConfig:
    """What a demonstration bag holds and how: topic names, camera rate and resolution."""

    topics: dict[str, str]
    world_frame: str
    camera_frame: str
    camera_rate_hz: float
    height: int
    width: int
    depth_scale: float
    label_encoding: str
    cloud_rate_hz: float
    joint_names: tuple[str, ...]
    compression: str
    index_file: str

    def __post_init__(self) -> None:
        if missing := [k for k in TOPIC_KEYS if k not in self.topics]:
            raise ConfigError(f"recording config: missing topics {missing}")
        for name, rate in (
            ("camera.rate_hz", self.camera_rate_hz),
            ("cloud.rate_hz", self.cloud_rate_hz),
        ):
            if not math.isfinite(rate) or rate < 0:
                raise ConfigError(f"recording config: {name} must be >= 0, got {rate!r}")
        if self.height <= 0 or self.width <= 0:
            raise ConfigError(f"recording config: bad camera size {self.height}x{self.width}")
        if not (math.isfinite(self.depth_scale) and self.depth_scale > 0):
            raise ConfigError(f"recording config: depth_scale must be > 0, got {self.depth_scale}")
        if self.label_encoding not in LABEL_ENCODINGS:
            raise ConfigError(
                f"recording config: label_encoding must be one of {sorted(LABEL_ENCODINGS)}, "
                f"got {self.label_encoding!r}"
            )
        if self.compression not in COMPRESSIONS:
            raise ConfigError(
                f"recording config: compression must be one of {COMPRESSIONS}, "
                f"got {self.compression!r}"
            )
        if len(self.joint_names) != len(set(self.joint_names)) or not self.joint_names:
            raise ConfigError("recording config: joint_names must be non-empty and unique")

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def max_label(self) -> int:
        return LABEL_ENCODINGS[self.label_encoding]

    def with_overrides(self, **changes: Any) -> RecordingConfig:
        """A copy with some fields replaced (validated again)."""
        return replace(self, **changes)

    @classmethod
    def from_mapping(cls, data: dict[str, Any], where: str = CONFIG_FILE) -> RecordingConfig:
        storage = require(data, "storage", where)
        frames = require(data, "frames", where)
        camera = require(data, "camera", where)
        cloud = require(data, "cloud", where)
        return cls(
            topics={str(k): str(v) for k, v in require(data, "topics", where).items()},
            world_frame=str(require(frames, "world", f"{where}: frames")),
            camera_frame=str(require(frames, "camera", f"{where}: frames")),
            camera_rate_hz=float(require(camera, "rate_hz", f"{where}: camera")),
            height=int(require(camera, "height", f"{where}: camera")),
            width=int(require(camera, "width", f"{where}: camera")),
            depth_scale=float(require(camera, "depth_scale", f"{where}: camera")),
            label_encoding=str(require(camera, "label_encoding", f"{where}: camera")),
            cloud_rate_hz=float(require(cloud, "rate_hz", f"{where}: cloud")),
            joint_names=tuple(str(n) for n in require(data, "joint_names", where)),
            compression=str(require(storage, "compression", f"{where}: storage")),
            index_file=str(require(storage, "index_file", f"{where}: storage")),
        )

    @classmethod
    @config_loader
    def load(cls, name: str = CONFIG_FILE) -> RecordingConfig:
        """Load and validate the recording configuration file."""
        return cls.from_mapping(load_yaml(name), where=name)
