"""The learned models of every skill a planner plans with, by the skill's name.

Each learned skill has its own models (its skill folder's models/: trajectory generators, the
q generator, the validator, the policy). The streams ask the set for the models of the skill a
BiOperation names (sample-biop-conf and test-safe-biop have the skill among their inputs);
a grasp is sampled with no skill in its inputs (sample-grasp: the arm and the object), so the
set also says which skills have a trajectory generator for an object (`tau_skills`).
A planning call takes the set `within` its deadline: models that wait on something outside
the process (the learned services) wait no longer than what is left of it.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from typing import Any

from svip.planning.deadline import Deadline
from svip.planning.streams import SkillModels


class SkillModelSet:
    """The SkillModels of each skill, in the planner's skill order: `of(skill)` (a ValueError
    for a skill it has none of lists the ones it has), `tau_skills(obj)` (the skills with a
    trajectory generator for `obj`), `names`, `dataset` (the skill dataset the models were
    drawn from, when they share one), `shared` (one SkillModels for several skills)."""

    def __init__(self, models: Mapping[str, SkillModels]) -> None:
        if not models:
            raise ValueError("skill models: no skill given")
        self._models = dict(models)

    @classmethod
    def shared(cls, models: SkillModels, skills: Iterable[str]) -> SkillModelSet:
        """One SkillModels serving every skill of `skills`: the demonstration models of a skill
        dataset (svip segment's: it holds every skill it found), or a planner given one skill's
        models."""
        return cls({name: models for name in skills})

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._models)

    def of(self, skill: str) -> SkillModels:
        if skill not in self._models:
            raise ValueError(
                f"no learned models of skill '{skill}' (the planner has models of "
                f"{', '.join(self._models)})"
            )
        return self._models[skill]

    def tau_skills(self, obj: str) -> tuple[str, ...]:
        """The skills whose models have a trajectory generator for `obj`, in the set's order.

        The rule for grasps: a grasp is sampled before the search knows which skill the object
        is picked for (a pick may serve any skill that starts holding it, or a place), so no
        one skill's generator can be chosen; the generators of these skills take turns, batch
        by batch (svip.planning.streams.SViPStreams.sample_grasp), so that each skill gets
        grasps like its own demonstrations' (its BiHoldGrasp test takes only those). With one
        skill that is exactly that skill's sequence of batches."""
        return tuple(name for name, models in self._models.items() if models.has_tau(obj))

    @property
    def dataset(self) -> Any:
        """The skill dataset (svip.scene_graph.dataset.SkillDataset) every skill's models were
        drawn from (demonstration models), or None (learned models have none)."""
        datasets = {id(getattr(m, "dataset", None)): getattr(m, "dataset", None) for m in self}
        return next(iter(datasets.values())) if len(datasets) == 1 else None

    def within(self, deadline: Deadline) -> SkillModelSet:
        """The same models, each that can be bounded (a `within` of its own: the learned
        services' clients) bounded by `deadline`; models in this process are as they are."""
        bounded = {}
        for name, models in self._models.items():
            within = getattr(models, "within", None)
            bounded[name] = within(deadline) if within is not None else models
        return SkillModelSet(bounded)

    def __iter__(self) -> Iterator[SkillModels]:
        return iter(self._models.values())

    def __len__(self) -> int:
        return len(self._models)


def model_set(models: SkillModels | SkillModelSet, skills: Iterable[str]) -> SkillModelSet:
    """`models` as a SkillModelSet of `skills`: a set as it is (a ValueError when it lacks one
    of them), one SkillModels shared by them."""
    skills = tuple(skills)
    if not isinstance(models, SkillModelSet):
        return SkillModelSet.shared(models, skills)
    missing = [s for s in skills if s not in models.names]
    if missing:
        raise ValueError(
            f"no learned models of skills {missing} (the planner has models of "
            f"{', '.join(models.names)})"
        )
    return models


__all__ = ["SkillModelSet", "model_set"]
