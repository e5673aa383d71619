"""A whole SViP trial in process (perceive, plan, execute, replan) under realistic perception:
depth noise, segmentation errors, a calibration error of the camera and frame latency."""

from __future__ import annotations

import pytest

from svip.config import config_path, load_yaml
from svip.evaluation.svip_agent import SViPAgent
from svip.learning.fitting import use_configured_threads
from svip.learning.skill_models import LearnedSkillModels
from svip.perception.settings import load_perception_config
from svip.skills.effects import load_effects


@pytest.mark.slow
@pytest.mark.xfail(
    reason="known gap (issue #10): under realistic masks the held peg's perceived frame is off "
    "by centimetres in most frames, so the insertion's effect is not seen and the executive "
    "replans until the episode limit (held-out xyh-ood: 0 of 10 insertions seen done)",
    strict=False,
)
def test_a_trial_succeeds_under_realistic_perception() -> None:
    use_configured_threads()
    learned = LearnedSkillModels.load(load_yaml("train.yaml")["models_dir"])
    profile = load_perception_config().profile("realistic")
    effects = load_effects([config_path(load_yaml("planner.yaml")["skills"])])
    policies = {"insert": learned.policy("insert")}
    agent = SViPAgent.from_models(learned, policies, effects, perception=profile)
    record = agent.run_trial("id", 2001)
    assert record.success, record.message
    assert record.sequence_length >= 7
