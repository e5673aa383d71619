"""The console's settings (config/console.yaml), typed and checked once where the console starts."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from svip.config import ConfigError, checked_keys, config_loader, load_yaml, require

CONFIG_NAME = "console.yaml"


def rgb(text: Any, where: str) -> tuple[int, int, int]:
    """'#rrggbb' -> (r, g, b) 0..255; a ConfigError naming `where` for anything else."""
    value = str(text)
    digits = value[1:] if value.startswith("#") else ""
    if len(digits) != 6 or any(c not in "0123456789abcdefABCDEF" for c in digits):
        raise ConfigError(f"{where}: expected a colour '#rrggbb', got {text!r}")
    return (int(digits[0:2], 16), int(digits[2:4], 16), int(digits[4:6], 16))


def _positive(raw: dict[str, Any], key: str, where: str) -> float:
    value = float(require(raw, key, where))
    if not value > 0:
        raise ConfigError(f"{where}: {key} must be > 0, got {value}")
    return value


@dataclass(frozen=True)
class StopSettings:
    """How Stop cancels the running plan and holds the arms (config/console.yaml `stop`)."""

    result_timeout_s: float
    quiet_s: float
    hold_speed: float
    hold_attempts: int
    hold_timeout_s: float


@dataclass(frozen=True)
class ConsoleSettings:
    host: str
    port: int
    max_points: int
    point_size_m: float
    arms_period_s: float
    cloud_period_s: float
    label_colours: dict[str, tuple[int, int, int]]
    other_colour: tuple[int, int, int]
    path_colours: dict[str, tuple[int, int, int]]
    box_colour: tuple[int, int, int]
    stop: StopSettings

    @classmethod
    @config_loader
    def load(cls, name: str = CONFIG_NAME) -> ConsoleSettings:
        raw = load_yaml(name)
        w = name
        keys = {
            "host", "port", "max_points", "point_size_m", "arms_period_s", "cloud_period_s",
            "label_colours", "other_colour", "path_colours", "box_colour", "stop",
        }  # fmt: skip
        checked_keys(raw, keys, w, "console settings")
        port = int(require(raw, "port", w))
        if not 0 <= port <= 65535:
            raise ConfigError(f"{w}: port must be in 0..65535, got {port}")
        stop = checked_keys(
            require(raw, "stop", w),
            {"result_timeout_s", "quiet_s", "hold_speed", "hold_attempts", "hold_timeout_s"},
            f"{w} stop",
            "stop settings",
        )
        attempts = int(require(stop, "hold_attempts", f"{w} stop"))
        if attempts < 1:
            raise ConfigError(f"{w} stop: hold_attempts must be >= 1, got {attempts}")
        labels = require(raw, "label_colours", w)
        paths = require(raw, "path_colours", w)
        if not isinstance(labels, dict) or not isinstance(paths, dict):
            raise ConfigError(f"{w}: label_colours and path_colours must be mappings")
        return cls(
            host=str(require(raw, "host", w)),
            port=port,
            max_points=int(_positive(raw, "max_points", w)),
            point_size_m=_positive(raw, "point_size_m", w),
            arms_period_s=_positive(raw, "arms_period_s", w),
            cloud_period_s=_positive(raw, "cloud_period_s", w),
            label_colours={str(k): rgb(v, f"{w} label_colours.{k}") for k, v in labels.items()},
            other_colour=rgb(require(raw, "other_colour", w), f"{w} other_colour"),
            path_colours={str(k): rgb(v, f"{w} path_colours.{k}") for k, v in paths.items()},
            box_colour=rgb(require(raw, "box_colour", w), f"{w} box_colour"),
            stop=StopSettings(
                result_timeout_s=_positive(stop, "result_timeout_s", f"{w} stop"),
                quiet_s=_positive(stop, "quiet_s", f"{w} stop"),
                hold_speed=_positive(stop, "hold_speed", f"{w} stop"),
                hold_attempts=attempts,
                hold_timeout_s=_positive(stop, "hold_timeout_s", f"{w} stop"),
            ),
        )
