"""The cell's tasks as declared in config/tasks.yaml (see that file for the keys).

A `TaskSpec` is one task: the gym-aloha MJCF it runs in, the declared objects it uses, its
setups file, the name of its reward (svip.cell.reward), the BiOperation that completes it and
its scripted demonstration (script name, settings file, default output folder).
`TaskRegistry` offers the tasks by name in file order; the first is the default (`insertion`).
Adding a task is data: an entry here, its setups file, and a reward and a script the code
already provides, or one new function of each.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

from svip.config import ConfigError, checked_keys, config_path, load_yaml, require
from svip.named_registry import NamedRegistry

CONFIG_NAME = "tasks.yaml"
_KEYS = {"mjcf", "objects", "setups", "reward", "skill", "demo", "success_hold_s"}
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
    reward: str  # svip.cell.reward REWARDS
    skill: str  # the BiOperation that completes it (the referee's DoneBiOp)
    setups: str  # the setups file, relative to config/
    objects: tuple[str, ...]
    demo: DemoSpec
    # the success rule must hold this long, consecutively (simulated seconds; 0: one step)
    success_hold_s: float = 0.0


class TaskRegistry(NamedRegistry[TaskSpec]):
    """The declared tasks by name, in file order; the first is the default."""

    kind = "task"

    def __init__(self, specs: list[TaskSpec], source: str = CONFIG_NAME) -> None:
        if not specs:
            raise ConfigError(f"{source}: no tasks declared")
        super().__init__({s.name: s for s in specs}, source)

    @classmethod
    def from_mapping(cls, raw: Mapping[str, Any], source: str = CONFIG_NAME) -> TaskRegistry:
        """From the mapping of tasks.yaml (task name -> declaration)."""
        return cls([_parse_task(str(n), t, source) for n, t in raw.items()], source)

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
    raw = checked_keys(raw, _KEYS, where, "the task's keys")
    demo = checked_keys(require(raw, "demo", where), _DEMO_KEYS, f"{where}.demo", "its keys")
    return TaskSpec(
        name=name,
        mjcf=str(require(raw, "mjcf", where)),
        objects=_names(require(raw, "objects", where), f"{where}.objects"),
        setups=str(require(raw, "setups", where)),
        reward=str(require(raw, "reward", where)),
        skill=str(require(raw, "skill", where)),
        demo=DemoSpec(
            script=str(require(demo, "script", f"{where}.demo")),
            config=str(require(demo, "config", f"{where}.demo")),
            out=str(require(demo, "out", f"{where}.demo")),
        ),
        success_hold_s=_hold(raw.get("success_hold_s", 0.0), f"{where}.success_hold_s"),
    )


def _hold(value: Any, where: str) -> float:
    try:
        hold = float(value)
    except (TypeError, ValueError):
        hold = float("nan")
    if not hold >= 0.0:
        raise ConfigError(f"{where}: a duration in seconds >= 0, got {value!r}")
    return hold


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
