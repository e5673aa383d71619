"""Assembling the SViP planner from its parts, in one place for every entry point: `svip eval`
(in process) and the planner node build it here, from the same defaults.

`PlannerSources` says where the parts come from: the switching conditions (`learned`: the
generators and validator of `svip train`, each skill's own; `demonstrations`: sampled from the
skill dataset of `svip segment`, one for every skill), the planner's YAML (its `skills` name the
skill folders, found by the registry, whose union gives the domain, the streams, the start
grasps and the skills' observable effects; `skills` given here replace them) and the ablations
of `svip eval --ablate`. Defaults: each skill folder's models/, train.yaml's dataset,
planner.yaml, learned switching, the skill folders under config/skills/. A models folder given
(`--models`) is the models of a planner of one skill.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from svip.config import config_dir, load_yaml
from svip.planning.ablation import ablate, parse_ablations
from svip.planning.model_set import SkillModelSet
from svip.planning.tamp import configured_skills
from svip.skills.registry import SkillFolder, SkillRegistry, find_skills

SWITCHING = ("learned", "demonstrations")  # where the switching conditions come from


@dataclass(frozen=True)
class PlannerSources:
    """Where an SViP planner's parts come from (see the module doc). Paths are as given
    (relative ones to the working directory); models_dir None: each skill folder's models/;
    dataset None: train.yaml's, under the project root; skills (): the planner YAML's.
    `skill_folders()` are the skills planned with, `models_dirs()` their models folders."""

    switching: str = "learned"
    models_dir: Path | None = None
    dataset: Path | None = None
    planner_config: str = "planner.yaml"
    ablations: tuple[str, ...] = ()
    skills: tuple[str, ...] = ()
    registry: SkillRegistry = field(default_factory=find_skills, compare=False)

    def __post_init__(self) -> None:
        if self.switching not in SWITCHING:
            raise ValueError(
                f"switching must be one of {', '.join(SWITCHING)}, got {self.switching!r}"
            )
        if self.dataset is None:  # train.yaml's paths are the project root's
            dataset = config_dir().parent / load_yaml("train.yaml")["dataset"]
            object.__setattr__(self, "dataset", dataset)
        object.__setattr__(self, "dataset", Path(self.dataset))
        if self.models_dir is not None:
            object.__setattr__(self, "models_dir", Path(self.models_dir))
        object.__setattr__(self, "skills", tuple(self.skills))
        object.__setattr__(self, "ablations", parse_ablations(self.ablations))

    def planner_yaml(self) -> dict[str, Any]:
        """The planner YAML, its `skills` those planned with (`skills` when given)."""
        config = load_yaml(self.planner_config)
        names = self.skills or configured_skills(config, self.planner_config)
        return {**config, "skills": list(names)}

    def skill_folders(self) -> tuple[SkillFolder, ...]:
        """The folders of the skills planned with; an unknown name is an UnknownSkillError
        that lists the registry's skills."""
        return self.registry.select(self.planner_yaml()["skills"])

    def models_dirs(self) -> dict[str, Path]:
        """Each skill's models folder (learned switching): `models_dir` for a planner of one
        skill, else each skill folder's models/ (a ValueError names `svip train` for one that
        has none)."""
        folders = self.skill_folders()
        if self.models_dir is None:
            return {f.name: f.trained_models_dir() for f in folders}
        if len(folders) != 1:
            raise ValueError(
                f"models folder {self.models_dir}: one skill's models, but the planner plans "
                f"with {', '.join(f.name for f in folders)}; leave it out to use each skill "
                "folder's models/"
            )
        return {folders[0].name: self.models_dir}

    def skill_dataset(self) -> Path:
        """The skill dataset folder of `svip segment`; a ValueError names the command that
        makes it when it has none."""
        if not (self.dataset / "skill_dataset.npz").is_file():
            raise ValueError(
                f"switching 'demonstrations': no skill dataset in {self.dataset} "
                "(make it with `svip segment DEMOS --out DIR`)"
            )
        return self.dataset


def switching_models(sources: PlannerSources) -> SkillModelSet:
    """The models the planner's streams sample each skill's switching conditions from
    (ablated): each skill's own learned models, or the demonstrations of one skill dataset
    that holds every skill (a skill it has no demonstrations of is a ValueError)."""
    if sources.switching == "learned":
        from svip.learning.skill_models import LearnedSkillModels

        dirs = sources.models_dirs()
        return SkillModelSet(
            {n: ablate(LearnedSkillModels.load(d, n), sources.ablations) for n, d in dirs.items()}
        )
    from svip.planning.demonstration_models import DemonstrationModels

    names = [f.name for f in sources.skill_folders()]
    models = DemonstrationModels.load(sources.skill_dataset())
    missing = [n for n in names if n not in models.q]
    if missing:
        raise ValueError(
            f"switching 'demonstrations': the skill dataset in {sources.dataset} has no "
            f"demonstrations of {missing} (it has {', '.join(sorted(models.q)) or 'none'})"
        )
    return SkillModelSet.shared(ablate(models, sources.ablations), names)


def build_planner(sources: PlannerSources, models: SkillModelSet | None = None):
    """The SViP planner of these sources; `models`: the skills' models when the entry point
    made them (the planner node's clients of the learned services), used as they are; None:
    switching_models(sources)."""
    from svip.planning.tamp import SViPPlanner

    config = sources.planner_yaml()
    if models is None:
        models = switching_models(sources)
    return SViPPlanner.for_skills(sources.skill_folders(), models, config)


def planner_effects(planner) -> dict:
    """The observable effects of the skills the planner plans with (its skill folders')."""
    from svip.skills.effects import load_effects

    return load_effects([s.path for s in planner.skills])
