"""Locating and loading the project's YAML configuration."""

from __future__ import annotations

import copy
import functools
import inspect
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import yaml

from svip.files import FileError

# libyaml's loader where it is built in (some ten times faster than the pure-Python one)
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_CACHE: dict[Path, tuple[tuple[int, int], dict[str, Any]]] = {}
T = TypeVar("T")


class ConfigError(FileError):
    """A configuration file is missing or malformed; the message names the file and the key."""


class MissingKey(ConfigError, KeyError):
    """A key the code needs is not in a configuration mapping (also a KeyError, for callers
    that look a key up and fall back)."""

    __str__ = ConfigError.__str__


class ConfigMapping(dict):
    """A mapping read from a configuration file: a key it lacks is a MissingKey naming the file
    and the key's place in it (`streams.safety_margin_m`), not a bare KeyError deep inside the
    code that wanted it."""

    where: str = "configuration"
    key_path: str = ""

    def __missing__(self, key: object) -> Any:
        place = f"{self.key_path}.{key}" if self.key_path else str(key)
        raise MissingKey(f"{self.where}: missing key '{place}'")


def _mapped(value: Any, where: str, key_path: str) -> Any:
    """A copy of parsed YAML whose mappings are ConfigMappings."""
    if isinstance(value, dict):
        out = ConfigMapping()
        out.where, out.key_path = where, key_path
        for k, v in value.items():
            out[k] = _mapped(v, where, f"{key_path}.{k}" if key_path else str(k))
        return out
    if isinstance(value, list):
        return [_mapped(v, where, f"{key_path}[{i}]") for i, v in enumerate(value)]
    return copy.deepcopy(value) if not isinstance(value, str | int | float | bool) else value


# written back as plain YAML mappings (node parameter files are made from them)
for _dumper in {yaml.SafeDumper, yaml.Dumper, getattr(yaml, "CSafeDumper", yaml.SafeDumper)}:
    _dumper.add_representer(ConfigMapping, yaml.representer.SafeRepresenter.represent_dict)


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
    """Load a YAML mapping; a missing, unreadable or non-YAML file or a non-mapping gives a
    ConfigError naming the file, and so does a key the caller wants that it lacks (the mappings
    are ConfigMappings). Each file is parsed once while it is unchanged (size and mtime);
    callers get their own copy."""
    path = config_path(str(name))
    if not path.is_file():
        raise ConfigError(f"configuration file not found: {path}")
    stat = path.stat()
    key, cached = (stat.st_mtime_ns, stat.st_size), _CACHE.get(path)
    if cached is None or cached[0] != key:
        cached = (key, _parse(path))
        _CACHE[path] = cached
    return _mapped(cached[1], str(path), "")


@contextmanager
def naming_file(name: str | Path) -> Iterator[None]:
    """Inside, an error of parsing the configuration file `name` (a KeyError, TypeError or
    ValueError from a typed loader's conversions) is a ConfigError naming the file's path."""
    path = config_path(str(name))
    try:
        yield
    except ConfigError as exc:
        head = exc.reason.split(":", 1)[0].split(" ", 1)[0]
        other = head.endswith((".yaml", ".yml", ".json")) and Path(head).name != path.name
        if str(path) in str(exc) or other:  # names this file already, or another one
            raise
        raise ConfigError(f"{path}: {_without_name(exc.reason, path)}", exc.hint) from exc
    except FileError:
        raise  # another file's (a bag, a checkpoint): it names itself
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        text = " ".join(str(exc).split()) or type(exc).__name__
        if isinstance(exc, KeyError):
            text = f"missing key {text}"
        raise ConfigError(f"{path}: {_without_name(text, path)}") from exc


def config_loader(load: Callable[..., T]) -> Callable[..., T]:
    """Decorates a typed loader whose argument `name` is its configuration file: the errors of
    its parsing name the file (see naming_file)."""
    signature = inspect.signature(load)

    @functools.wraps(load)
    def loader(*args: Any, **kwargs: Any) -> T:
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        with naming_file(bound.arguments["name"]):
            return load(*args, **kwargs)

    return loader


def _without_name(text: str, path: Path) -> str:
    """A message that names the file by its bare name ('cell.yaml: ...'), without the name."""
    for lead in (f"{path}: ", f"{path} ", f"{path.name}: ", f"{path.name} "):
        if text.startswith(lead):
            return text[len(lead) :]
    return text


def _parse(path: Path) -> dict[str, Any]:
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read it ({exc.strerror})") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a YAML text file (byte {exc.start} is not UTF-8)") from exc
    try:
        data = yaml.load(text, Loader=_LOADER)
    except yaml.YAMLError as exc:
        said = " ".join(str(exc).split()).replace(' in "<unicode string>",', " at")
        raise ConfigError(f"{path}: not valid YAML: {said}") from exc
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
