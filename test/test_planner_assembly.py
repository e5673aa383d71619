"""The one assembly of the SViP planner (svip.planning.assembly), as `svip eval` and the
planner node build it."""

from __future__ import annotations

from pathlib import Path

import pytest

from svip.config import config_dir, load_yaml
from svip.planning.assembly import PlannerSources, build_planner, planner_effects


def test_the_defaults_are_the_skill_folders_models_and_train_yamls_dataset() -> None:
    sources = PlannerSources()
    train, root = load_yaml("train.yaml"), config_dir().parent
    assert sources.switching == "learned"
    assert sources.models_dirs() == {"insert": config_dir() / "skills" / "insert" / "models"}
    assert sources.dataset == root / train["dataset"]
    given = PlannerSources(models_dir=Path("elsewhere"))  # one skill's models (--models)
    assert given.models_dirs() == {"insert": Path("elsewhere")}
    assert given.dataset == root / train["dataset"]


def test_bad_sources_are_named(tmp_path) -> None:
    with pytest.raises(ValueError, match="switching must be one of learned, demonstrations"):
        PlannerSources(switching="oracle")
    with pytest.raises(ValueError, match=r"--ablate: unknown \['policy'\]"):
        PlannerSources(ablations=("policy",))
    with pytest.raises(ValueError, match=r"no skill dataset in .* `svip segment DEMOS --out DIR`"):
        build_planner(PlannerSources(switching="demonstrations", dataset=tmp_path))


def test_the_shipped_planner_plans_with_the_insertions_effect() -> None:
    planner = build_planner(PlannerSources(ablations=("validator",)))
    effects = planner_effects(planner)
    assert set(effects) == {"insert"} and effects["insert"].objects == ("peg", "socket")
    assert "insert" in {a.name for a in planner.domain.actions}
    assert [s.name for s in planner.skills] == ["insert"]  # planner.yaml's skills
    # the ablated validator says every skill start is safe
    assert type(planner.models.of("insert")).__name__ == "WithoutValidator"
