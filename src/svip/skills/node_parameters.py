"""The parameters of a node that serves one skill (the policy runner, the switching-condition
and the feasibility services): each one left empty means its skill folder's (skill.yaml, and
the models/ that `svip train` writes there), so that a node serves a new skill given only its
name. ROS parameters cannot be empty lists: a list of one "" counts as empty."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from svip.config import config_dir
from svip.skills.registry import SkillFolder


@dataclass(frozen=True)
class SkillNodeParameters:
    """A skill node's resolved parameters: the checkpoint folder, the policy's clouds, the
    objects with a trajectory generator with their grippers and checkpoints, the sub-goal that
    says the skill is done."""

    skill: str
    models_dir: Path
    policy_objects: tuple[str, ...]
    tau_objects: tuple[str, ...]
    grippers: tuple[str, ...]
    tau_generators: tuple[str, ...]
    subgoal: str


def _given(values: Sequence[str]) -> tuple[str, ...]:
    return tuple(v for v in values if v)


def skill_node_parameters(
    folder: SkillFolder,
    models_dir: str = "",
    policy_objects: Sequence[str] = (),
    tau_objects: Sequence[str] = (),
    grippers: Sequence[str] = (),
    tau_generators: Sequence[str] = (),
    subgoal: str = "",
) -> SkillNodeParameters:
    """The parameters as given, the empty ones the skill folder's: models_dir its models/ (a
    relative one is under config/), the objects skill.yaml's, the grippers the holders of the
    tau objects, the generators `tau_<object>.pt`, the sub-goal (DoneBiOp <skill>). A ValueError
    when the tau objects, grippers and generators do not pair up."""
    if models_dir:
        models = Path(models_dir)
        models = models if models.is_absolute() else config_dir() / models
    else:
        models = folder.models_dir
    taus = _given(tau_objects) or folder.tau_objects
    holders = _given(grippers) or tuple(folder.holder(o) for o in taus)
    files = _given(tau_generators) or tuple(f"tau_{o}.pt" for o in taus)
    if not len(taus) == len(holders) == len(files):
        raise ValueError(
            f"skill '{folder.name}': objects ({len(taus)}), grippers ({len(holders)}) and "
            f"tau_generators ({len(files)}) must have the same length"
        )
    return SkillNodeParameters(
        skill=folder.name,
        models_dir=models,
        policy_objects=_given(policy_objects) or folder.policy_objects,
        tau_objects=taus,
        grippers=holders,
        tau_generators=files,
        subgoal=subgoal or folder.subgoal,
    )


__all__ = ["SkillNodeParameters", "skill_node_parameters"]
