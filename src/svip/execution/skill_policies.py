"""The policies of the learned skills the executive runs, by the skill's name, each loaded from
its models folder (`svip train`'s) the first time a plan step names the skill: a plan that
never runs a skill never loads its policy."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path

from svip.execution.cell import PolicyStepper
from svip.learning.models_manifest import MANIFEST, read_models_manifest


class SkillPolicies(Mapping[str, PolicyStepper]):
    """skill -> a runner of its policy (svip.learning.skill_models.SkillPolicyRunner), loaded
    on first use from the skill's models folder. Made from `models_dirs` (skill -> folder);
    a folder without a trained policy is a ValueError here, before any trial."""

    def __init__(self, models_dirs: Mapping[str, str | Path]) -> None:
        self.models_dirs = {name: Path(d) for name, d in models_dirs.items()}
        for name, folder in self.models_dirs.items():
            path = folder / MANIFEST
            parts = read_models_manifest(folder, name)["parts"] if path.is_file() else {}
            if "policy" not in parts:
                raise ValueError(
                    f"skill '{name}': no trained policy in {folder} "
                    f"(make it with `svip train --parts policy --out {folder}`)"
                )
        self._loaded: dict[str, PolicyStepper] = {}

    def __getitem__(self, skill: str) -> PolicyStepper:
        if skill not in self.models_dirs:
            raise KeyError(skill)
        if skill not in self._loaded:
            from svip.learning.skill_models import LearnedSkillModels

            models = LearnedSkillModels.load(self.models_dirs[skill], skill)
            self._loaded[skill] = models.policy(skill)
        return self._loaded[skill]

    def loaded(self) -> tuple[str, ...]:
        """The skills whose policy was loaded so far."""
        return tuple(self._loaded)

    def __iter__(self) -> Iterator[str]:
        return iter(self.models_dirs)

    def __len__(self) -> int:
        return len(self.models_dirs)


__all__ = ["SkillPolicies"]
