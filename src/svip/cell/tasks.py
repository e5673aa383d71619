"""The cell's tasks as declared in config/tasks.yaml (see that file for the keys).

A `TaskSpec` is one task: the gym-aloha MJCF it runs in, the declared objects it uses, its
setups file, the BiOperations it judges each with its success rule (`SuccessRule`: a reward of
svip.cell.reward by name, the objects it looks at, how long it must hold), and its scripted
demonstration (script name, settings file, default output folder) where it has one.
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
_KEYS = {
    "mjcf",
    "objects",
    "setups",
    "reward",
    "skill",
    "skills",
    "demo",
    "success_hold_s",
    "episode_limit_s",
    "planning_limit_s",
    "fixtures",
}
_DEMO_KEYS = {"script", "config", "out"}
_RULE_KEYS = {"reward", "objects", "success_hold_s"}


@dataclass(frozen=True)
class DemoSpec:
    """A task's scripted demonstration: the script's name (svip.demos.scripts), its settings
    file, and where `svip demos --task` records by default."""

    script: str
    config: str
    out: str


@dataclass(frozen=True)
class SuccessRule:
    """How the referee judges (DoneBiOp skill) in a task: the reward (svip.cell.reward REWARDS)
    whose success rule must have held, for success_hold_s in a row, since the reset; `objects`
    are the ones the rule looks at (the transfer's cube)."""

    skill: str
    reward: str
    objects: tuple[str, ...]
    success_hold_s: float = 0.0


@dataclass(frozen=True)
class TaskSpec:
    """One cell task (config/tasks.yaml)."""

    name: str
    mjcf: str
    setups: str  # the setups file, relative to config/
    objects: tuple[str, ...]
    rules: tuple[SuccessRule, ...]  # the BiOperations the referee judges; the first completes it
    demo: DemoSpec | None = None  # None: no scripted demonstration (the combined task)
    episode_limit_s: float | None = None  # None: evaluation.yaml's referee limit
    planning_limit_s: float | None = None  # None: evaluation.yaml's referee limit
    # fixed objects (objects.yaml, `added:`) in every scene of the task, where the cell's
    # layout has them (the bin): known to the planner as fixtures, as a real cell's are
    fixtures: tuple[str, ...] = ()

    @property
    def skill(self) -> str:
        """The BiOperation that completes the task (its first rule's)."""
        return self.rules[0].skill

    @property
    def skills(self) -> tuple[str, ...]:
        """Every BiOperation the task's referee judges, the completing one first."""
        return tuple(r.skill for r in self.rules)

    @property
    def reward(self) -> str:
        """The completing skill's reward, the one a trial's reward figures report."""
        return self.rules[0].reward

    def rule(self, skill: str) -> SuccessRule:
        """The success rule of one of the task's skills; a ValueError names the judged ones."""
        for rule in self.rules:
            if rule.skill == skill:
                return rule
        raise ValueError(
            f"task {self.name!r} judges no DoneBiOp {skill!r} (it judges: {', '.join(self.skills)})"
        )

    def demo_spec(self) -> DemoSpec:
        """Its scripted demonstration; a ValueError for a task without one."""
        if self.demo is None:
            raise ValueError(f"task {self.name!r} has no scripted demonstration (tasks.yaml)")
        return self.demo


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
    objects = _names(require(raw, "objects", where), f"{where}.objects")
    limit = raw.get("episode_limit_s")
    planning = raw.get("planning_limit_s")
    return TaskSpec(
        name=name,
        mjcf=str(require(raw, "mjcf", where)),
        objects=objects,
        setups=str(require(raw, "setups", where)),
        rules=_rules(raw, objects, where),
        demo=None if raw.get("demo") is None else _demo(raw["demo"], f"{where}.demo"),
        episode_limit_s=None if limit is None else _seconds(limit, f"{where}.episode_limit_s"),
        planning_limit_s=None
        if planning is None
        else _seconds(planning, f"{where}.planning_limit_s"),
        fixtures=_fixtures(raw.get("fixtures", []), objects, f"{where}.fixtures"),
    )


def _fixtures(values: Any, objects: tuple[str, ...], where: str) -> tuple[str, ...]:
    if not isinstance(values, list | tuple):
        raise ConfigError(f"{where}: expected a list of object names, got {values!r}")
    names = tuple(str(v) for v in values)
    if unknown := [n for n in names if n not in objects]:
        raise ConfigError(f"{where}: {unknown} are not the task's objects")
    return names


def _demo(raw: Any, where: str) -> DemoSpec:
    demo = checked_keys(raw, _DEMO_KEYS, where, "its keys")
    return DemoSpec(
        script=str(require(demo, "script", where)),
        config=str(require(demo, "config", where)),
        out=str(require(demo, "out", where)),
    )


def _rules(raw: Mapping[str, Any], objects: tuple[str, ...], where: str) -> tuple[SuccessRule, ...]:
    """`skill` + `reward` (+ `success_hold_s`): one rule on the task's objects; or `skills`:
    {skill: {reward, objects, success_hold_s}}, several, the first completing the task."""
    if "skills" in raw:
        if "skill" in raw or "reward" in raw or "success_hold_s" in raw:
            raise ConfigError(f"{where}: give either skills: or skill: and reward:, not both")
        table = raw["skills"]
        if not isinstance(table, Mapping) or not table:
            raise ConfigError(f"{where}.skills: expected {{skill: {{reward: ...}}}}, got {table!r}")
        rules = []
        for skill, rule in table.items():
            at = f"{where}.skills.{skill}"
            rule = checked_keys(rule, _RULE_KEYS, at, "a rule's keys")
            mine = _names(rule.get("objects", list(objects)), f"{at}.objects")
            if unknown := [o for o in mine if o not in objects]:
                raise ConfigError(f"{at}.objects: {unknown} are not the task's objects")
            rules.append(
                SuccessRule(
                    skill=str(skill),
                    reward=str(require(rule, "reward", at)),
                    objects=mine,
                    success_hold_s=_hold(rule.get("success_hold_s", 0.0), f"{at}.success_hold_s"),
                )
            )
        return tuple(rules)
    return (
        SuccessRule(
            skill=str(require(raw, "skill", where)),
            reward=str(require(raw, "reward", where)),
            objects=objects,
            success_hold_s=_hold(raw.get("success_hold_s", 0.0), f"{where}.success_hold_s"),
        ),
    )


def _seconds(value: Any, where: str) -> float:
    seconds = _hold(value, where)
    if not seconds > 0:
        raise ConfigError(f"{where}: a duration in seconds > 0, got {value!r}")
    return seconds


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
