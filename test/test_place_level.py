"""place-level, the planner's action for a leaning object (the tilted insertion's peg on its
bar): the perceived lean (PerceivedObject.pitch, read from the cloud) is asserted as (Leaning o),
and the real planner's plan picks the peg, sets it down level beside where it leaned
(sample-level-placement: leaning_set_down_shift_m toward its low end) and picks it again; a flat
peg's plan has no place-level. The setting is a required key of planner.yaml's streams."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from svip.cell.bridge import CellBridge
from svip.cell.cell_config import cell_config
from svip.config import ConfigError, config_dir
from svip.execution.cell import InProcessCell
from svip.perception.settings import load_perception_config
from svip.planning.scene import TABLE_Z, pose_matrix
from svip.planning.streams import StreamSettings
from svip.planning.tamp import leaning_facts, load_domain
from svip.skills.operators import primitive_actions
from svip.skills.registry import find_skills

# The ramp the tilted setups are measured with (test_tilted_setups.RAMP_STEP_M)
RAMP_STEP_M = 0.005


@pytest.fixture(scope="module")
def agent():
    from svip.evaluation.svip_agent import SViPAgent
    from svip.learning.fitting import use_configured_threads
    from svip.learning.skill_models import LearnedSkillModels
    from svip.skills.effects import load_effects

    use_configured_threads()
    skills = find_skills()
    learned = LearnedSkillModels.load(skills.get("insert").models_dir)
    effects = load_effects([skills.get("insert").path])
    return SViPAgent.from_models(learned, {"insert": learned.policy("insert")}, effects, skills)


def _perceived(setup: str, seed: int):
    """The scene as the realistic camera profile first sees it (the ramp kept for `tilted`)."""
    config = load_perception_config()
    if setup == "tilted":
        config = replace(config, cloud=replace(config.cloud, ramp_step_m=RAMP_STEP_M))
    bridge = CellBridge(setup, seed, on_limit="clip", task="insertion", perception=config)
    try:
        scene, _ = InProcessCell(bridge, profile=config.profile("realistic"), seed=seed).observe()
    finally:
        bridge.close()
    return scene


def test_the_shipped_skill_folders_have_the_primitives_build_domain_makes() -> None:
    """Both skill folders' domain.pddl (svip segment's output) hold the motion primitives as
    svip.skills.operators writes them, place-level with its Leaning conditions among them."""
    made = {a.name: a for a in primitive_actions()}
    assert "place-level" in made
    for name in ("insert", "handoff"):
        shipped = load_domain(find_skills().get(name))
        for action, schema in made.items():
            got = shipped.action(action)
            assert (got.parameters, set(got.precondition), set(got.add), set(got.delete)) == (
                schema.parameters,
                set(schema.precondition),
                set(schema.add),
                set(schema.delete),
            ), (name, action)
        assert "sample-level-placement" in {s.name for s in shipped.streams}


def test_a_missing_set_down_shift_names_the_file_and_the_key(tmp_path) -> None:
    text = (config_dir() / "planner.yaml").read_text()
    kept = [line for line in text.splitlines() if "leaning_set_down_shift_m" not in line]
    assert len(kept) == len(text.splitlines()) - 1
    path = tmp_path / "planner.yaml"
    path.write_text("\n".join(kept) + "\n")
    with pytest.raises(
        ConfigError, match=r"planner\.yaml: missing key '.*leaning_set_down_shift_m'"
    ):
        StreamSettings.load(str(path))


def test_the_planner_sets_a_leaning_peg_down_level_and_a_flat_one_not(agent) -> None:
    """Tilted dev seed 7001 (realistic): the peg is read leaning, and the plan is pick,
    place-level, pick of the peg before the insertion; the level pose is upright on the table
    at the peg's model height, leaning_set_down_shift_m (or a placement clearance or few more)
    along its axis toward its low end, and the second pick takes it there. The flat `id` seed
    7000: nothing leans and no place-level is planned."""
    shift = StreamSettings.load().level_shift
    scene = _perceived("tilted", 7001)
    assert leaning_facts(scene) == {("Leaning", "peg")}
    result = agent.planner.plan(scene, "(DoneBiOp insert)", 60.0, seed=7001)
    assert result.plan is not None, result.reason
    labels = result.plan.skeleton()
    level = labels.index("place-level(right,peg)")
    picks = [k for k, label in enumerate(labels) if label == "pick(right,peg)"]
    assert len(picks) == 2 and picks[0] < level < picks[1], labels
    assert labels[-1] == "insert" and "transfer(right,peg)" not in labels[:level], labels
    step = result.plan.steps[level]
    pose = np.asarray(step.values["?p"])
    peg = scene.objects["peg"]
    assert pose.shape == (4,)
    assert pose[2] == pytest.approx(TABLE_Z + cell_config().objects["peg"].rest_z)
    axis = pose_matrix(peg.pose)[:3, 0]
    low = -np.sign(axis[2]) * axis[:2] / np.linalg.norm(axis[:2])
    moved = pose[:2] - peg.centre[:2]
    assert shift - 1e-9 <= moved @ low <= shift + 0.061, moved
    assert abs(moved @ np.array([-low[1], low[0]])) < 1e-9
    again = result.plan.steps[picks[1]]
    assert np.allclose(np.asarray(again.values["?p"]), pose)

    flat = _perceived("id", 7000)
    assert leaning_facts(flat) == set()
    result = agent.planner.plan(flat, "(DoneBiOp insert)", 60.0, seed=7000)
    assert result.plan is not None, result.reason
    assert not [s for s in result.plan.steps if s.action == "place-level"]
