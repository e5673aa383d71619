"""The skill folders: one folder per learned skill, `config/skills/<name>/`, found by a registry.

A skill folder holds what the robot knows of one skill, each file made by a command:

- domain.pddl, stream.pddl: the skill's BiOperation with the motion primitives, and the
  streams (`svip segment`);
- effect.json: its observable effect (`svip segment`);
- skill_grasps.json: the grasps it starts from (`svip segment`);
- models/: its learned generators, validator and policy (`svip train`);
- skill.yaml: its declaration (written by hand, last): its name (the PDDL action's, and the
  folder's), the cell task it was cut from, which arm holds which object, the order of the
  policy's object clouds and the objects with a trajectory generator.

`find_skills` reads every folder under the skills root that has a skill.yaml (a folder without
one is a skill still being made, and is no skill yet); entry points build the registry once and
pass the folders down.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from svip.action_layout import ARMS
from svip.config import ConfigError, config_dir, load_yaml

SKILL_FILE = "skill.yaml"
DOMAIN_FILE, STREAM_FILE = "domain.pddl", "stream.pddl"
EFFECT_FILE, GRASPS_FILE = "effect.json", "skill_grasps.json"
MODELS_DIR, MODELS_MANIFEST = "models", "manifest.json"

# skill.yaml's keys, each required, and the optional ones
KEYS = ("name", "task", "holders", "policy_objects", "tau_objects")
OPTIONAL_KEYS = ("policy_augment",)
# the files `svip segment` writes that a skill folder must have
SEGMENT_FILES = (DOMAIN_FILE, STREAM_FILE, EFFECT_FILE, GRASPS_FILE)


def default_skills_root() -> Path:
    """Where the skill folders are: config/skills/."""
    return config_dir() / "skills"


def _names(value: Any, key: str, where: Path) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
        raise ConfigError(f"{where}: '{key}' must be a non-empty list of names, got {value!r}")
    if len(set(value)) != len(value):
        raise ConfigError(f"{where}: '{key}' names an object twice: {value}")
    return tuple(value)


@dataclass(frozen=True)
class SkillFolder:
    """One skill folder, read from its skill.yaml: the skill's name, task, holders (object ->
    arm), policy_objects (the policy's cloud order) and tau_objects (one trajectory generator
    each), and the paths of its files. `holder(o)` is the arm holding o during the skill,
    `subgoal` the sub-goal that says it is done."""

    name: str
    path: Path
    task: str
    holders: Mapping[str, str]
    policy_objects: tuple[str, ...]
    tau_objects: tuple[str, ...]
    # the skill's policy training augmentation, over learning.yaml's policy.augment
    policy_augment: Mapping[str, float] = field(default_factory=dict)

    # the paths of its files (from `path`)
    domain: Path = field(init=False)
    streams: Path = field(init=False)
    effect: Path = field(init=False)
    grasps: Path = field(init=False)
    models_dir: Path = field(init=False)

    def __post_init__(self) -> None:
        files = {"domain": DOMAIN_FILE, "streams": STREAM_FILE, "effect": EFFECT_FILE}
        files |= {"grasps": GRASPS_FILE, "models_dir": MODELS_DIR}
        for name, file in files.items():
            object.__setattr__(self, name, self.path / file)

    def holder(self, obj: str) -> str:
        if obj not in self.holders:
            raise ValueError(f"skill '{self.name}': no arm holds '{obj}' (holders {self.holders})")
        return self.holders[obj]

    @property
    def subgoal(self) -> str:
        """The sub-goal that says the skill is done: its observable effect, seen."""
        return f"(DoneBiOp {self.name})"

    def trained_models_dir(self) -> Path:
        """models/, with a ValueError naming `svip train` when it holds no trained models."""
        if not (self.models_dir / MODELS_MANIFEST).is_file():
            raise ValueError(
                f"skill '{self.name}': no trained models in {self.models_dir} "
                f"(make them with `svip train --out {self.models_dir}`)"
            )
        return self.models_dir

    @classmethod
    def read(cls, folder: str | Path) -> SkillFolder:
        """The skill folder at `folder` (its skill.yaml and the files `svip segment` writes); a
        ConfigError names the file and what is wrong with it."""
        folder = Path(folder)
        where = folder / SKILL_FILE
        raw = load_yaml(where)
        unknown = sorted(set(raw) - set(KEYS) - set(OPTIONAL_KEYS))
        if unknown:
            known = ", ".join(KEYS + OPTIONAL_KEYS)
            raise ConfigError(f"{where}: unknown keys {unknown} (known: {known})")
        missing = [k for k in KEYS if k not in raw]
        if missing:
            raise ConfigError(f"{where}: missing keys {missing}")
        name, task = raw["name"], raw["task"]
        for key, value in (("name", name), ("task", task)):
            if not isinstance(value, str) or not value:
                raise ConfigError(f"{where}: '{key}' must be a non-empty string, got {value!r}")
        # one name: the PDDL action's, the folder's (the registry finds a skill by its folder)
        if folder.name != name:
            raise ConfigError(
                f"{where}: the skill is named '{name}' but its folder '{folder.name}': "
                "the folder must be named as the skill (the PDDL action)"
            )
        holders = raw["holders"]
        if not isinstance(holders, dict) or not holders:
            raise ConfigError(f"{where}: 'holders' must map objects to arms, got {holders!r}")
        bad = {o: a for o, a in holders.items() if not isinstance(o, str) or a not in ARMS}
        if bad:
            raise ConfigError(f"{where}: 'holders': arms must be one of {ARMS}, got {bad}")
        policy_objects = _names(raw["policy_objects"], "policy_objects", where)
        tau_objects = _names(raw["tau_objects"], "tau_objects", where)
        unheld = [o for o in tau_objects if o not in holders]
        if unheld:
            raise ConfigError(f"{where}: 'tau_objects' {unheld} have no arm in 'holders'")
        for file in SEGMENT_FILES:
            if not (folder / file).is_file():
                raise ConfigError(
                    f"skill '{name}': {folder / file} not found (make it with `svip segment "
                    f"DEMOS --out DIR` and copy the skill's files into {folder})"
                )
        augment = raw.get("policy_augment") or {}
        if not isinstance(augment, dict) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and v >= 0
            for v in augment.values()
        ):
            raise ConfigError(
                f"{where}: 'policy_augment' must map names to numbers >= 0, got {augment!r}"
            )
        return cls(
            name, folder, task, dict(holders), policy_objects, tau_objects,
            {str(k): float(v) for k, v in augment.items()},
        )  # fmt: skip


class UnknownSkillError(ValueError):
    """A skill name no skill folder has; the message lists the known skills."""


class SkillRegistry:
    """The skill folders by name: `get(name)` (an UnknownSkillError lists the known skills),
    `select` (several, in the order given), `names`, iteration in name order."""

    def __init__(self, folders: Iterable[SkillFolder], root: Path | None = None) -> None:
        self.root = root
        self._folders: dict[str, SkillFolder] = {}
        for folder in sorted(folders, key=lambda f: f.name):
            if folder.name in self._folders:
                raise ConfigError(
                    f"skill '{folder.name}' in two folders: "
                    f"{self._folders[folder.name].path} and {folder.path}"
                )
            self._folders[folder.name] = folder

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._folders)

    def get(self, name: str) -> SkillFolder:
        if name not in self._folders:
            where = f" in {self.root}" if self.root is not None else ""
            raise UnknownSkillError(
                f"unknown skill '{name}'; the skill folders{where} have: "
                f"{', '.join(self._folders) or 'none'}"
            )
        return self._folders[name]

    def select(self, names: Iterable[str]) -> tuple[SkillFolder, ...]:
        """The folders of `names`, in their order (a name given twice is an error)."""
        names = list(names)
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"skills {twice} given twice")
        return tuple(self.get(n) for n in names)

    def __iter__(self) -> Iterator[SkillFolder]:
        return iter(self._folders.values())

    def __len__(self) -> int:
        return len(self._folders)


def find_skills(root: str | Path | None = None) -> SkillRegistry:
    """Every skill folder under `root` (default config/skills/): each subfolder with a
    skill.yaml."""
    root = Path(root) if root is not None else default_skills_root()
    if not root.is_dir():
        raise ConfigError(f"skill folders: {root} is not a folder")
    folders = [SkillFolder.read(d) for d in sorted(root.iterdir()) if (d / SKILL_FILE).is_file()]
    return SkillRegistry(folders, root)


__all__ = [
    "SKILL_FILE",
    "SkillFolder",
    "SkillRegistry",
    "UnknownSkillError",
    "default_skills_root",
    "find_skills",
]
