"""The skill folders (svip.skills.registry): the shipped one is found, a second folder is a
second skill whose BiOperation joins the planner's domain (svip.planning.tamp.load_domain),
bad folders get errors naming what is wrong, and the skill nodes' empty parameters are the
folder's (svip.skills.node_parameters)."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from svip.config import ConfigError, config_dir
from svip.planning.skill_grasps import GraspTolerance, SkillGrasps
from svip.planning.tamp import load_domain, skill_facts
from svip.skills.effects import load_effects
from svip.skills.node_parameters import skill_node_parameters
from svip.skills.registry import SkillFolder, UnknownSkillError, find_skills

SHIPPED = config_dir() / "skills" / "insert"


def copy_skill(root: Path, name: str) -> Path:
    """The shipped folder (without its models) as skill `name`: skill.yaml, the PDDL action,
    its effect and its grasps renamed."""
    folder = root / name
    shutil.copytree(SHIPPED, folder, ignore=shutil.ignore_patterns("models"))
    yaml = (folder / "skill.yaml").read_text()
    (folder / "skill.yaml").write_text(yaml.replace("name: insert", f"name: {name}"))
    for pddl in ("domain.pddl",):
        text = (folder / pddl).read_text()
        (folder / pddl).write_text(re.sub(r"\binsert\b", name, text))
    for file in ("effect.json", "skill_grasps.json"):
        text = (folder / file).read_text()
        (folder / file).write_text(text.replace('"skill": "insert"', f'"skill": "{name}"'))
    return folder


@pytest.fixture
def two_skills(tmp_path):
    root = tmp_path / "skills"
    root.mkdir()
    shutil.copytree(SHIPPED, root / "insert", ignore=shutil.ignore_patterns("models"))
    copy_skill(root, "insert2")
    (root / "half_made").mkdir()  # no skill.yaml yet: not a skill
    return root


def test_the_registry_finds_the_shipped_skill() -> None:
    registry = find_skills()
    assert "insert" in registry.names
    insert = registry.get("insert")
    assert insert.path == SHIPPED and insert.task == "insertion"
    assert insert.holders == {"peg": "right", "socket": "left"}
    assert insert.domain.is_file() and insert.streams.is_file() and insert.grasps.is_file()
    assert insert.trained_models_dir() == SHIPPED / "models"
    with pytest.raises(UnknownSkillError, match=r"unknown skill 'stack'.*have: .*insert"):
        registry.get("stack")


def test_skill_yaml_says_what_the_shipped_checkpoints_were_trained_with() -> None:
    insert = find_skills().get("insert")
    manifest = json.loads((insert.models_dir / "manifest.json").read_text())
    assert manifest["skill"] == insert.name
    parts = manifest["parts"]
    assert tuple(parts["policy"]["metrics"]["objects"]) == insert.policy_objects
    taus = {r["metrics"]["object"]: r["checkpoint"] for k, r in parts.items() if k[:4] == "tau_"}
    assert set(taus) == set(insert.tau_objects)
    # the demonstrated holders: the domain's start grasps (BiHolds insert arm object)
    holds = {f[2:] for f in skill_facts(load_domain(insert)) if f[0] == "BiHolds"}
    assert holds == {(arm, obj) for obj, arm in insert.holders.items()}


def test_a_second_folder_is_a_second_skill_in_the_union_domain(two_skills) -> None:
    registry = find_skills(two_skills)
    assert registry.names == ("insert", "insert2")
    skills = registry.select(["insert", "insert2"])
    domain = load_domain(skills)
    alone = load_domain(registry.get("insert"))
    # the first folder's actions as they were, then the second's skill
    assert [a.name for a in domain.actions] == [*(a.name for a in alone.actions), "insert2"]
    assert {"insert", "insert2"} <= {c for c, t in domain.constants.items() if t == "skill"}
    assert domain.streams == alone.streams and set(domain.axioms) == set(alone.axioms)
    assert domain.action("insert") == alone.action("insert")
    # each skill's start grasps and effect from its own folder
    roles = {(a, h, o) for f in skill_facts(domain) if f[0] == "BiHolds" for a, h, o in [f[1:]]}
    tolerance = GraspTolerance(2.0, 0.008)
    assert SkillGrasps.read([s.grasps for s in skills], tolerance).roles == roles
    assert set(load_effects([s.path for s in skills])) == {"insert", "insert2"}
    with pytest.raises(ValueError, match=r"skills \['insert'\] given twice"):
        registry.select(["insert", "insert"])


def test_a_skill_in_two_domains_or_a_conflicting_primitive_is_an_error(two_skills) -> None:
    registry = find_skills(two_skills)
    with pytest.raises(ValueError, match="skill 'insert' in both"):
        load_domain([registry.get("insert"), two_skills / "insert"])
    domain = two_skills / "insert2" / "domain.pddl"
    text = domain.read_text()
    changed = text.replace("(On ?o ?r) (Kin ?h ?o ?p ?g ?q ?t) (Reachable ?h ?p)", "(On ?o ?r)")
    assert changed != text
    domain.write_text(changed)
    with pytest.raises(ValueError, match=r"primitive 'pick' differs between .*insert2"):
        load_domain(registry.select(["insert", "insert2"]))
    domain.write_text(text.replace("(:action insert2", "(:action stack"))
    with pytest.raises(ValueError, match="must hold its BiOperation 'insert2'"):
        load_domain(SkillFolder.read(two_skills / "insert2"))


def test_bad_skill_folders_are_named(tmp_path) -> None:
    folder = copy_skill(tmp_path, "insert")
    misnamed = tmp_path / "insertion"
    folder.rename(misnamed)
    with pytest.raises(ConfigError, match="named 'insert' but its folder 'insertion'"):
        SkillFolder.read(misnamed)
    misnamed.rename(folder)
    yaml = (folder / "skill.yaml").read_text()
    (folder / "skill.yaml").write_text(yaml + "aliases: [insertion]\n")
    with pytest.raises(ConfigError, match=r"unknown keys \['aliases'\]"):
        SkillFolder.read(folder)
    (folder / "skill.yaml").write_text(
        yaml.replace("tau_objects: [socket, peg]", "tau_objects: [pole]")
    )
    with pytest.raises(ConfigError, match=r"'tau_objects' \['pole'\] have no arm"):
        SkillFolder.read(folder)
    (folder / "skill.yaml").write_text(yaml + "policy_augment: {proprio_noise: -0.1}\n")
    with pytest.raises(ConfigError, match=r"'policy_augment' must map names to numbers >= 0"):
        SkillFolder.read(folder)
    (folder / "skill.yaml").write_text(yaml + "policy_augment: {proprio_noise: 0.02}\n")
    assert SkillFolder.read(folder).policy_augment == {"proprio_noise": 0.02}
    assert SkillFolder.read(SHIPPED).policy_augment == {}  # learning.yaml's alone
    (folder / "skill.yaml").write_text(yaml)
    (folder / "domain.pddl").unlink()
    with pytest.raises(ConfigError, match=r"domain.pddl not found .*`svip segment"):
        find_skills(tmp_path)
    shutil.copy(SHIPPED / "domain.pddl", folder / "domain.pddl")
    with pytest.raises(ValueError, match=r"no trained models .*`svip train --out"):
        SkillFolder.read(folder).trained_models_dir()


def test_skill_node_parameters_default_to_the_skill_folder() -> None:
    insert = find_skills().get("insert")
    empty = skill_node_parameters(insert, "", [""], [""], [""], [""], "")
    assert empty == skill_node_parameters(insert)
    assert empty.models_dir == SHIPPED / "models"
    assert empty.policy_objects == ("peg", "socket")
    assert empty.tau_objects == ("socket", "peg")
    assert empty.grippers == ("left", "right")
    assert empty.tau_generators == ("tau_socket.pt", "tau_peg.pt")
    assert empty.subgoal == "(DoneBiOp insert)"
    # explicit parameters win; the grippers and generators follow the objects given
    given = skill_node_parameters(
        insert, "elsewhere", tau_objects=["peg"], subgoal="(On peg table)"
    )
    assert given.models_dir == config_dir() / "elsewhere"
    assert given.tau_objects == ("peg",) and given.grippers == ("right",)
    assert given.tau_generators == ("tau_peg.pt",) and given.subgoal == "(On peg table)"
    assert skill_node_parameters(insert, "/abs/models").models_dir == Path("/abs/models")
    with pytest.raises(ValueError, match="must have the same length"):
        skill_node_parameters(insert, tau_objects=["peg", "socket"], grippers=["right"])
    with pytest.raises(ValueError, match="no arm holds 'pole'"):
        skill_node_parameters(insert, tau_objects=["pole"])


def test_the_registry_finds_the_shipped_handoff() -> None:
    """The second skill is data only: the segment's files and a skill.yaml (one object, held
    by the right arm at the start; the left takes it)."""
    handoff = find_skills().get("handoff")
    assert handoff.task == "handoff" and handoff.path == SHIPPED.parent / "handoff"
    assert handoff.holders == {"cube": "right"}
    assert handoff.policy_objects == handoff.tau_objects == ("cube",)
    assert "(:action handoff" in handoff.domain.read_text()
    assert handoff.subgoal == "(DoneBiOp handoff)"
