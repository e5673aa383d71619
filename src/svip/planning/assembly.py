"""Assembling the SViP planner from its parts, in one place for every entry point: `svip eval`
(in process) and the planner node build it here, from the same defaults.

`PlannerSources` says where the parts come from: the switching conditions (`learned`: the
generators and validator of `svip train`; `demonstrations`: sampled from the skill dataset of
`svip segment`), the planner's YAML (its `skills` name the skill folders, found by the
registry, whose union gives the domain, the streams, the start grasps and the skills' observable
effects) and the ablations of `svip eval --ablate`. Defaults: the models of train.yaml's skill
(its skill folder's models/), train.yaml's dataset, planner.yaml, learned switching, the skill
folders under config/skills/.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from svip.config import config_dir, load_yaml
from svip.planning.ablation import ablate, parse_ablations
from svip.skills.registry import SkillRegistry, find_skills

SWITCHING = ("learned", "demonstrations")  # where the switching conditions come from


@dataclass(frozen=True)
class PlannerSources:
    """Where an SViP planner's parts come from (see the module doc). Paths are as given
    (relative ones to the working directory); models_dir None: the skill folder's models/ of
    train.yaml's skill; dataset None: train.yaml's, under the project root."""

    switching: str = "learned"
    models_dir: Path | None = None
    dataset: Path | None = None
    planner_config: str = "planner.yaml"
    ablations: tuple[str, ...] = ()
    registry: SkillRegistry = field(default_factory=find_skills, compare=False)

    def __post_init__(self) -> None:
        if self.switching not in SWITCHING:
            raise ValueError(
                f"switching must be one of {', '.join(SWITCHING)}, got {self.switching!r}"
            )
        train = load_yaml("train.yaml") if self.models_dir is None or self.dataset is None else {}
        root = config_dir().parent  # train.yaml's paths are the project root's
        models = self.models_dir
        if models is None:
            models = self.registry.get(str(train["skill"])).models_dir
        dataset = self.dataset if self.dataset is not None else root / train["dataset"]
        object.__setattr__(self, "models_dir", Path(models))
        object.__setattr__(self, "dataset", Path(dataset))
        object.__setattr__(self, "ablations", parse_ablations(self.ablations))

    def skill_dataset(self) -> Path:
        """The skill dataset folder of `svip segment`; a ValueError names the command that
        makes it when it has none."""
        if not (self.dataset / "skill_dataset.npz").is_file():
            raise ValueError(
                f"switching 'demonstrations': no skill dataset in {self.dataset} "
                "(make it with `svip segment DEMOS --out DIR`)"
            )
        return self.dataset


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

    return SViPPlanner.from_config(
        switching_models(sources), sources.registry, sources.planner_config
    )


def planner_effects(planner) -> dict:
    """The observable effects of the skills the planner plans with (its skill folders')."""
    from svip.skills.effects import load_effects

    return load_effects([s.path for s in planner.skills])
