"""A whole SViP trial in process (perceive, plan, execute, replan) under realistic perception:
depth noise, segmentation errors, a calibration error of the camera and frame latency."""

from __future__ import annotations

import pytest

from svip.evaluation.svip_agent import SViPAgent
from svip.learning.fitting import use_configured_threads
from svip.learning.skill_models import LearnedSkillModels
from svip.perception.settings import load_perception_config
from svip.skills.effects import load_effects
from svip.skills.registry import find_skills


@pytest.mark.slow
def test_a_trial_succeeds_under_realistic_perception() -> None:
    use_configured_threads()
    skills = find_skills()
    learned = LearnedSkillModels.load(skills.get("insert").models_dir)
    profile = load_perception_config().profile("realistic")
    effects = load_effects([skills.get("insert").path])
    policies = {"insert": learned.policy("insert")}
    agent = SViPAgent.from_models(learned, policies, effects, skills, perception=profile)
    record = agent.run_trial("id", 2001)
    assert record.success, record.message
    # the robot saw it done too: held objects carried by their grippers' kinematics through
    # the frames whose masks perception rules out (before, under realistic masks, the
    # insertion was never seen done)
    assert record.agent_verdict, record.message
    assert record.sequence_length >= 7
