"""Assembling the SViP planner from its parts, in one place for every entry point: `svip eval`
(in process) and the planner node build it here, from the same defaults.

`PlannerSources` says where the parts come from: the switching conditions (`learned`: the
generators and validator of `svip train`; `demonstrations`: sampled from the skill dataset of
`svip segment`), the planner's YAML (its skill folder gives the domain, the streams and the
skills' observable effects) and the ablations of `svip eval --ablate`. Defaults: train.yaml's
models_dir and skills, planner.yaml, learned switching.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from svip.config import config_dir, config_path, load_yaml
from svip.planning.ablation import ablate, parse_ablations

SWITCHING = ("learned", "demonstrations")  # where the switching conditions come from


@dataclass(frozen=True)
class PlannerSources:
    """Where an SViP planner's parts come from (see the module doc). Paths are as given
    (relative ones to the working directory); None: train.yaml's, under the project root."""

    switching: str = "learned"
    models_dir: Path | None = None
    skills: Path | None = None
    planner_config: str = "planner.yaml"
    ablations: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.switching not in SWITCHING:
            raise ValueError(
                f"switching must be one of {', '.join(SWITCHING)}, got {self.switching!r}"
            )
        train = load_yaml("train.yaml") if self.models_dir is None or self.skills is None else {}
        root = config_dir().parent  # train.yaml's paths are the project root's
        models = self.models_dir if self.models_dir is not None else root / train["models_dir"]
        skills = self.skills if self.skills is not None else root / train["skills"]
        object.__setattr__(self, "models_dir", Path(models))
        object.__setattr__(self, "skills", Path(skills))
        object.__setattr__(self, "ablations", parse_ablations(self.ablations))

    def skill_dataset(self) -> Path:
        """The skill dataset folder of `svip segment`; a ValueError names the command that
        makes it when it has none."""
        if not (self.skills / "skill_dataset.npz").is_file():
            raise ValueError(
                f"switching 'demonstrations': no skill dataset in {self.skills} "
                "(make it with `svip segment DEMOS --out DIR`)"
            )
        return self.skills


def switching_models(sources: PlannerSources) -> Any:
    """The SkillModels the planner's streams sample switching conditions from (ablated)."""
    if sources.switching == "learned":
        from svip.learning.skill_models import LearnedSkillModels

        models = LearnedSkillModels.load(sources.models_dir)
    else:
        from svip.planning.demonstration_models import DemonstrationModels

        models = DemonstrationModels.load(sources.skill_dataset())
    return ablate(models, sources.ablations)


def build_planner(sources: PlannerSources):
    """The SViP planner of these sources."""
    from svip.planning.tamp import SViPPlanner

    return SViPPlanner.from_config(switching_models(sources), sources.planner_config)


def planner_effects(planner) -> dict:
    """The observable effects of the skills the planner plans with (its skill folder's)."""
    from svip.skills.effects import load_effects

    return load_effects([config_path(planner.config["skills"])])
