"""`svip train --set SECTION.KEY=VALUE`: a value of a learning.yaml section's training run
changed for one training (the learning rate of the policy: `policy.lr=3e-4`), in whichever run
(quick or full) the training uses.

Rules, and why:
- KEY is a key the section's training runs already have (steps, batch_size, lr, ...): a typo
  must be an error that lists them, not a setting nobody reads.
- The value takes the type of the value it replaces (an integer for steps, a number for lr) and
  the changed runs are parsed as learning.yaml's are, so that a bad one stops the command
  before any training, naming the option.
- `seed` is not one: --seed sets every run's seed, and a sweep varies it by that name.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

from svip.config import ConfigError
from svip.learning.fitting import SECTIONS, train_config


@dataclass(frozen=True)
class RunOverride:
    """One --set: `section`'s training-run key `key` set to `value`."""

    section: str
    key: str
    value: int | float

    @property
    def name(self) -> str:
        return f"{self.section}.{self.key}"

    @classmethod
    def parse(cls, text: str, learning: dict[str, Any]) -> RunOverride:
        """SECTION.KEY=VALUE, checked against learning.yaml's sections (`learning`)."""
        name, sep, value = text.partition("=")
        section, dot, key = name.strip().partition(".")
        if not sep or not dot or not value.strip():
            raise ValueError(f"--set {text!r}: expected SECTION.KEY=VALUE, e.g. policy.lr=3e-4")
        return cls.of(section, key, value.strip(), learning)

    @classmethod
    def of(cls, section: str, key: str, value: str, learning: dict[str, Any]) -> RunOverride:
        if section not in SECTIONS:
            raise ValueError(f"--set {section}.{key}: no section {section!r} "
                             f"(choose from {', '.join(SECTIONS)})")  # fmt: skip
        runs = learning[section]["train"]
        keys = sorted(set(runs["quick"]) & set(runs["full"]) - {"seed"})
        if key not in keys:
            raise ValueError(f"--set {section}.{key}: no training-run key {key!r} in {section} "
                             f"(choose from {', '.join(keys)}; --seed sets the seed)")  # fmt: skip
        kind = type(runs["full"][key])
        try:
            number = kind(value) if kind is int else float(value)
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise ValueError(f"--set {section}.{key}={value}: must be {what}") from None
        if not math.isfinite(number) or number < 0 or (key == "lr" and number == 0):
            raise ValueError(f"--set {section}.{key}={value}: must be finite and >= 0 (lr > 0)")
        override = cls(section, key, number)
        try:  # the changed runs parse as learning.yaml's do
            changed = apply_overrides(learning[section], section, (override,))
            for quick in (True, False):
                train_config(changed, quick, section)
        except (ConfigError, ValueError) as exc:
            raise ValueError(f"--set {section}.{key}={value}: {exc}") from exc
        return override


def apply_overrides(
    section: dict[str, Any], name: str, overrides: tuple[RunOverride, ...]
) -> dict[str, Any]:
    """A copy of learning.yaml section `name` with the overrides of that section in both of
    its training runs."""
    out = copy.deepcopy(section)
    for override in overrides:
        if override.section == name:
            for run in out["train"].values():
                run[override.key] = override.value
    return out
