"""A planner of several learned skills: each skill's switching conditions come from that skill's
own models (svip.planning.model_set), found by the registry in its skill folder. The second
skill here is the insertion copied under another name (insert2): its own folder, its own
loaded models (the same files), so that which models a stream asked is seen by counting."""

from __future__ import annotations

import re
import shutil
from collections import Counter
from pathlib import Path

import pytest
import yaml

from svip.cell.bridge import CellBridge
from svip.config import config_dir, load_yaml
from svip.execution.cell import InProcessCell
from svip.execution.skill_policies import SkillPolicies
from svip.learning.skill_models import LearnedSkillModels
from svip.planning.assembly import PlannerSources, build_planner
from svip.planning.streams import SViPStreams
from svip.planning.tamp import LEARNED_SKILL
from svip.skills.registry import UnknownSkillError, find_skills

SHIPPED = config_dir() / "skills" / "insert"
SPIED = ("sample_tau", "sample_q", "biop_distance")


def copy_skill(root: Path, name: str) -> Path:
    """config/skills/insert copied to root/<name>, the skill renamed there: the PDDL action,
    skill.yaml's name and the skill named in its effect, grasps and models' manifest."""
    folder = root / name
    shutil.copytree(SHIPPED, folder)
    domain = folder / "domain.pddl"
    domain.write_text(re.sub(r"\binsert\b", name, domain.read_text()))
    for file in ("effect.json", "skill_grasps.json", "models/manifest.json"):
        path = folder / file
        path.write_text(path.read_text().replace('"skill": "insert"', f'"skill": "{name}"'))
    spec = folder / "skill.yaml"
    spec.write_text(re.sub(r"^name: insert\b", f"name: {name}", spec.read_text(), flags=re.M))
    return folder


@pytest.fixture(scope="module")
def registry(tmp_path_factory):
    root = tmp_path_factory.mktemp("skills")
    shutil.copytree(SHIPPED, root / "insert")
    copy_skill(root, "insert2")
    return find_skills(root)


def spy(planner) -> Counter:
    """Counts (skill, method) of every call the streams make to each skill's loaded models: the
    real methods, wrapped."""
    calls: Counter = Counter()
    for name in planner.models.names:
        models = planner.models.of(name)
        for method in SPIED:
            real = getattr(models, method)

            def counted(*args, _real=real, _key=(name, method), **kw):
                calls[_key] += 1
                return _real(*args, **kw)

            setattr(models, method, counted)
    return calls


def perceived(setup: str, seed: int):
    bridge = CellBridge(setup, seed, on_limit="clip")
    try:
        return InProcessCell(bridge).observe()[0]
    finally:
        bridge.close()


@pytest.fixture(scope="module")
def planner(registry):
    return build_planner(PlannerSources(skills=("insert", "insert2"), registry=registry))


def test_each_skill_has_its_own_models(registry, planner) -> None:
    assert [s.name for s in planner.skills] == ["insert", "insert2"]
    assert planner.models.names == ("insert", "insert2")
    assert planner.models.of("insert") is not planner.models.of("insert2")
    assert planner.models.tau_skills("peg") == ("insert", "insert2")
    assert planner.models.tau_skills("pole") == ()  # geometric grasps
    actions = {a.name for a in planner.domain.actions}
    assert {"insert", "insert2"} <= actions
    with pytest.raises(ValueError, match=r"no learned models of skill 'fly'.*insert, insert2"):
        planner.models.of("fly")
    # a models folder given is one skill's: with two skills it is an error, not a guess
    two = PlannerSources(
        models_dir=SHIPPED / "models", skills=("insert", "insert2"), registry=registry
    )
    with pytest.raises(ValueError, match=r"one skill's models.*insert, insert2"):
        two.models_dirs()
    # the models in a skill's folder must be that skill's
    with pytest.raises(
        ValueError,
        match=r"manifest.json: the models are of skill 'insert', not 'insert2'; run `svip train "
        r"--skill insert2`",
    ):
        LearnedSkillModels.load(SHIPPED / "models", "insert2")


def test_a_goal_of_the_second_skill_plans_with_its_models(planner) -> None:
    calls = spy(planner)
    result = planner.plan(perceived("id", 3), "(DoneBiOp insert2)", time_limit=120, seed=3)
    assert result.solved, result.reason
    skills = [s.action for s in result.plan.steps if s.kind == LEARNED_SKILL]
    assert skills == ["insert2"]
    assert len(result.plan) == 7
    # insert2's switching conditions from insert2's q generator, none from insert's
    assert calls["insert2", "sample_q"] > 0 and calls["insert", "sample_q"] == 0
    # grasps: the generators of both skills take turns, the first batch the first skill's
    assert calls["insert", "sample_tau"] > 0

    # SafeBiOp with insert2's validator: the pole stands in the skill's way (unsafe)
    calls.clear()
    result = planner.plan(perceived("unsafe", 0), "(DoneBiOp insert2)", time_limit=120, seed=0)
    assert result.solved, result.reason
    assert [s.action for s in result.plan.steps if s.kind == LEARNED_SKILL] == ["insert2"]
    assert calls["insert2", "biop_distance"] > 0 and calls["insert", "biop_distance"] == 0
    assert calls["insert2", "sample_q"] > 0 and calls["insert", "sample_q"] == 0


def test_the_skills_grasp_generators_take_turns(planner) -> None:
    calls = spy(planner)
    streams = SViPStreams(perceived("id", 3), planner.models, planner.settings, seed=0)
    per_batch = 2 * streams.settings.tau_batch  # each sample, and it turned by pi
    grasps = list(zip(range(2 * per_batch), streams.sample_grasp("right", "peg"), strict=False))
    assert len(grasps) == 2 * per_batch
    assert calls["insert", "sample_tau"] == 1 and calls["insert2", "sample_tau"] == 1


def test_the_first_skill_plans_as_with_it_alone(planner) -> None:
    alone = build_planner(PlannerSources())  # planner.yaml's skills: [insert]
    assert [s.name for s in alone.skills] == ["insert"]
    scene = perceived("id", 3)
    calls = spy(planner)
    both = planner.plan(scene, "(DoneBiOp insert)", time_limit=120, seed=3)
    one = alone.plan(scene, "(DoneBiOp insert)", time_limit=120, seed=3)
    assert both.solved and one.solved, (both.reason, one.reason)
    assert both.plan.skeleton() == one.plan.skeleton()
    # The same steps, each with the same constants (arms, objects, the arms' start
    # configurations), and the second skill's generators never asked. Not the generated
    # values: the planner's search walks sets of names in hash order (decisions, "Evaluation
    # on Ray"), which the second skill's facts change, and may bind another of the q
    # generator's starts (seed 3: the left transfer's ?q2 1 cm apart on PYTHONHASHSEED=2, the
    # same on 1, with motions fixed by counts; seed 3 alone, on 0, plans four motions, all
    # direct). The motions themselves: test_motion_determinism.
    for a, b in zip(both.plan.steps, one.plan.steps, strict=True):
        assert a.action == b.action and a.arguments.keys() == b.arguments.keys()
        generated = set(a.values) | set(b.values)
        for key in b.arguments:
            if key not in generated:
                assert a.arguments[key] == b.arguments[key], (a.label, key)
    assert calls["insert", "sample_q"] > 0 and calls["insert2", "sample_q"] == 0


def test_an_unknown_skill_is_named_with_the_known_ones(registry, tmp_path) -> None:
    with pytest.raises(UnknownSkillError, match=r"unknown skill 'handoff'.*insert, insert2"):
        build_planner(PlannerSources(skills=("insert", "handoff"), registry=registry))
    settings = load_yaml("planner.yaml") | {"skills": ["insert2", "handoff"]}
    path = tmp_path / "planner.yaml"
    path.write_text(yaml.safe_dump(settings))
    with pytest.raises(UnknownSkillError, match=r"unknown skill 'handoff'.*insert, insert2"):
        build_planner(PlannerSources(planner_config=str(path), registry=registry))


def test_policies_are_each_skills_loaded_when_first_asked(registry) -> None:
    sources = PlannerSources(skills=("insert", "insert2"), registry=registry)
    policies = SkillPolicies(sources.models_dirs())
    assert set(policies) == {"insert", "insert2"} and policies.loaded() == ()
    runner = policies["insert2"]
    assert policies.loaded() == ("insert2",) and policies["insert2"] is runner
    assert runner.objects == ("peg", "socket")
    assert policies.get("fly") is None  # the executive: "no learned policy for skill 'fly'"


def test_the_executive_runs_the_policy_and_effect_of_the_skill_a_step_names(
    registry, planner
) -> None:
    """(DoneBiOp insert2) executed in the simulated cell: the plan's insert2 step loads and runs
    insert2's policy (insert's is never loaded) and is done when insert2's effect is seen."""
    from svip.execution.executive import Executive
    from svip.learning.fitting import use_configured_threads
    from svip.planning.assembly import planner_effects

    use_configured_threads()
    sources = PlannerSources(skills=("insert", "insert2"), registry=registry)
    policies = SkillPolicies(sources.models_dirs())
    effects = planner_effects(planner)
    assert set(effects) == {"insert", "insert2"}
    bridge = CellBridge("id", 3, on_limit="clip")
    try:
        events: list[str] = []
        executive = Executive(
            planner, InProcessCell(bridge), policies, on_event=events.append, effects=effects
        )
        result = executive.run(goal="(DoneBiOp insert2)", seed=3)
        assert result.success, (result.message, events)
        assert executive.done == {"insert2"} and policies.loaded() == ("insert2",)
        assert any(e.startswith("policy insert2: effect seen") for e in events), events
    finally:
        bridge.close()
