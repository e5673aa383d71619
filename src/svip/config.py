"""Locating and loading the project's YAML configuration."""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import Any

import yaml

# libyaml's loader where it is built in (some ten times faster than the pure-Python one)
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_CACHE: dict[Path, tuple[tuple[int, int], dict[str, Any]]] = {}


class ConfigError(ValueError):
    """A configuration file is missing or malformed; the message names the file and the key."""


def config_dir() -> Path:
    """The configuration folder: $SVIP_CONFIG_DIR, else the repository's `config/`."""
    override = os.environ.get("SVIP_CONFIG_DIR")
    if override:
        return Path(override)
    return Path(__file__).resolve().parents[2] / "config"


def config_path(name: str) -> Path:
    """Path of a configuration file given relative to the configuration folder (or absolute)."""
    path = Path(name)
    if not path.is_absolute() and not path.exists():
        path = config_dir() / name
    return path


def load_yaml(name: str | Path) -> dict[str, Any]:
    """Load a YAML mapping; a missing file or a non-mapping gives a ConfigError naming the file.
    Each file is parsed once while it is unchanged (size and mtime); callers get their own copy."""
    path = config_path(str(name))
    if not path.is_file():
        raise ConfigError(f"configuration file not found: {path}")
    stat = path.stat()
    key, cached = (stat.st_mtime_ns, stat.st_size), _CACHE.get(path)
    if cached is None or cached[0] != key:
        cached = (key, _parse(path))
        _CACHE[path] = cached
    return copy.deepcopy(cached[1])


def _parse(path: Path) -> dict[str, Any]:
    try:
        with path.open() as f:
            data = yaml.load(f, Loader=_LOADER)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def checked_keys(raw: Any, known: set[str], where: str, what: str) -> dict[str, Any]:
    """`raw` itself when it is a mapping whose keys are all `known`; else a ConfigError naming
    `where` and the keys (`what`: what the mapping declares, for the message)."""
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: expected a mapping of {what}")
    if unknown := sorted(set(raw) - known):
        raise ConfigError(f"{where}: unknown keys {unknown} (known: {sorted(known)})")
    return raw


def require(mapping: dict[str, Any], key: str, where: str) -> Any:
    """mapping[key], or a ConfigError that names `where` and the missing key."""
    if key not in mapping:
        raise ConfigError(f"{where}: missing key '{key}'")
    return mapping[key]
