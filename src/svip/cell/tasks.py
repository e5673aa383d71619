"""The cell's tasks as declared in config/tasks.yaml (see that file for the keys).

A `TaskSpec` is one task: the gym-aloha MJCF it runs in, the declared objects it uses, its
setups file, the name of its reward (svip.cell.reward) and its scripted demonstration (script
name, settings file, default output folder). `TaskRegistry` offers the tasks by name in file
order; the first is the default (`insertion`). Adding a task is data: an entry here, its setups
file, and a reward and a script the code already provides, or one new function of each.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

from svip.config import ConfigError, config_path, load_yaml, require

CONFIG_NAME = "tasks.yaml"
_KEYS = {"mjcf", "objects", "setups", "reward", "demo"}
_DEMO_KEYS = {"script", "config", "out"}


@dataclass(frozen=True)
class DemoSpec:
    """A task's scripted demonstration: the script's name (svip.demos.scripts), its settings
    file, and where `svip demos --task` records by default."""

    script: str
    config: str
    out: str


@dataclass(frozen=True)
class TaskSpec:
    """One cell task (config/tasks.yaml)."""

    name: str
    mjcf: str
    objects: tuple[str, ...]
    setups: str  # the setups file, relative to config/
    reward: str
    demo: DemoSpec


class TaskRegistry(Mapping[str, TaskSpec]):
    """The declared tasks by name, in file order; the first is the default."""

    def __init__(self, specs: list[TaskSpec], source: str = CONFIG_NAME) -> None:
        if not specs:
            raise ConfigError(f"{source}: no tasks declared")
        self.source = source
        self._specs = {s.name: s for s in specs}

    @classmethod
    def from_mapping(cls, raw: Mapping[str, Any], source: str = CONFIG_NAME) -> TaskRegistry:
        """From the mapping of tasks.yaml (task name -> declaration)."""
        return cls([_parse_task(str(n), t, source) for n, t in raw.items()], source)

    def __getitem__(self, name: str) -> TaskSpec:
        if name not in self._specs:
            raise KeyError(f"unknown task {name!r}; {self.source} declares: {self._known()}")
        return self._specs[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._specs)

    def __len__(self) -> int:
        return len(self._specs)

    def _known(self) -> str:
        return ", ".join(self._specs)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._specs)

    @property
    def default(self) -> TaskSpec:
        """The first declared task (the insertion)."""
        return next(iter(self._specs.values()))


def _names(values: Any, where: str) -> tuple[str, ...]:
    if not isinstance(values, list | tuple) or not values:
        raise ConfigError(f"{where}: expected a non-empty list of names, got {values!r}")
    return tuple(str(v) for v in values)


def _parse_task(name: str, raw: Any, source: str) -> TaskSpec:
    where = f"{source} {name}"
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: expected a mapping of the task's keys")
    if unknown := sorted(set(raw) - _KEYS):
        raise ConfigError(f"{where}: unknown keys {unknown} (known: {sorted(_KEYS)})")
    demo = require(raw, "demo", where)
    if not isinstance(demo, dict):
        raise ConfigError(f"{where}.demo: expected {{script, config, out}}")
    if unknown := sorted(set(demo) - _DEMO_KEYS):
        raise ConfigError(f"{where}.demo: unknown keys {unknown} (known: {sorted(_DEMO_KEYS)})")
    return TaskSpec(
        name=name,
        mjcf=str(require(raw, "mjcf", where)),
        objects=_names(require(raw, "objects", where), f"{where}.objects"),
        setups=str(require(raw, "setups", where)),
        reward=str(require(raw, "reward", where)),
        demo=DemoSpec(
            script=str(require(demo, "script", f"{where}.demo")),
            config=str(require(demo, "config", f"{where}.demo")),
            out=str(require(demo, "out", f"{where}.demo")),
        ),
    )


def load_task_registry(name: str = CONFIG_NAME) -> TaskRegistry:
    """The registry of a tasks file (config/tasks.yaml by default)."""
    return TaskRegistry.from_mapping(load_yaml(name), str(config_path(name)))


@cache
def task_registry(name: str = CONFIG_NAME) -> TaskRegistry:
    """The registry of the project's tasks, loaded once per file name."""
    return load_task_registry(name)


def task_spec(name: str | None = None) -> TaskSpec:
    """A task of the project's registry by name (None: the default task); a KeyError lists
    the declared tasks."""
    registry = task_registry()
    return registry.default if name is None else registry[name]


def default_task_name() -> str:
    return task_registry().default.name
