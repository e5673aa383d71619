"""The referee (svip.evaluation.referee): goals judged on the simulator's true state, obstacle
contacts, uprightness and the episode limit; and whole trials in which only the referee can read
the simulator's success, reward and true poses (everything that acts reads joints and frames)."""

from __future__ import annotations

import dataclasses
import sys

import mujoco
import numpy as np
import pytest

from svip.cell.env import InsertionCell, yaw_quaternion
from svip.evaluation.referee import EpisodeLimitReached, Referee, RefereeSettings
from svip.scene_graph.settings import Region


@pytest.fixture
def cell() -> InsertionCell:
    return InsertionCell(on_limit="clip")


def place(cell: InsertionCell, name: str, xyz, quaternion=(1.0, 0.0, 0.0, 0.0)) -> None:
    adr = cell._object_qpos_adr(name)
    cell.data.qpos[adr : adr + 3] = xyz
    cell.data.qpos[adr + 3 : adr + 7] = quaternion
    mujoco.mj_forward(cell.model, cell.data)


def hold_still(cell: InsertionCell, steps: int) -> None:
    for _ in range(steps):
        cell.step(cell.command)


def test_done_insert_is_the_peg_on_the_pin(cell: InsertionCell) -> None:
    cell.reset("id", 0)
    referee = Referee(cell)
    assert not referee.goal_holds("(DoneBiOp insert)")
    # the socket held in the air, the peg pushed onto the pin (as test_cell_env's reward 4)
    place(cell, "socket", [-0.05, 0.5, 0.2])
    place(cell, "peg", [-0.05 + 0.10 - 0.001, 0.5, 0.2])
    cell.step(cell.command)
    assert referee.goal_holds("(DoneBiOp insert)")  # reached once: it stays done
    assert referee.verdict("(DoneBiOp insert)").success


def test_on_and_in_are_judged_on_true_poses(cell: InsertionCell) -> None:
    cell.reset("id", 0)
    pad = Region("pad", 0.0, 0.31, 0.0, 0.05, 0.04)
    referee = Referee(cell, regions=(pad,))
    assert referee.goal_holds("(On peg table)")
    assert not referee.goal_holds("(On peg pad)")
    place(cell, "peg", [0.0, 0.31, cell.rest_z("peg")], yaw_quaternion(0.3))
    assert referee.goal_holds("(and (On peg pad) (not (On socket pad)))")
    place(cell, "peg", [0.0, 0.31, 0.2])  # lifted over the pad: not on it
    assert not referee.goal_holds("(On peg pad)")


@pytest.mark.parametrize(
    ("goal", "error"),
    [
        ("(DoneBiOp handoff)", "cannot judge DoneBiOp 'handoff'"),
        ("(On peg nowhere)", "no region 'nowhere'"),
        ("(On cube table)", "no object 'cube'"),
        ("(AtGrasp left peg)", "cannot judge"),
        ("(On peg", "unbalanced"),
        ("(and)", "empty conjunction"),  # as the planner refuses it
    ],
)
def test_what_the_referee_cannot_judge_is_an_error(cell: InsertionCell, goal, error) -> None:
    cell.reset("id", 0)
    with pytest.raises(ValueError, match=error):
        Referee(cell).goal_holds(goal)


def test_an_obstacle_touched_by_anything_but_a_finger_fails_the_trial(cell) -> None:
    placement = cell.reset("unsafe", 0)
    referee = Referee(cell)
    assert referee.obstacles == ("pole",)
    hold_still(cell, 5)
    assert not referee.contacts  # standing on the table is allowed
    # the peg dropped against the pole's side
    radius = cell.cfg.objects["pole"].shape.radius
    pole = placement.pose("pole")
    place(cell, "peg", [pole.x + radius + 0.01, pole.y, cell.rest_z("peg")])
    hold_still(cell, 5)
    assert "pole-red_peg" in referee.contacts
    verdict = referee.verdict("(On pole table)")
    assert not verdict.success and "obstacle touched: pole-red_peg" in verdict.reason
    assert verdict.obstacle_contacts == ["pole-red_peg"]


def test_an_obstacle_knocked_over_fails_the_trial(cell: InsertionCell) -> None:
    placement = cell.reset("unsafe", 0)
    referee = Referee(cell)
    assert referee.upright("pole")
    lying = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]  # turned 90 deg about x
    place(cell, "pole", [placement.pose("pole").x, placement.pose("pole").y, 0.03], lying)
    verdict = referee.verdict("(DoneBiOp insert)")
    assert not verdict.obstacles_upright and "does not stand upright" in verdict.reason


def test_the_episode_limit_counts_every_control_step(cell: InsertionCell) -> None:
    cell.reset("id", 0)
    settings = dataclasses.replace(RefereeSettings.load(), episode_limit_s=0.1)  # 5 steps
    referee = Referee(cell, settings)
    hold_still(cell, 5)
    with pytest.raises(EpisodeLimitReached, match=r"episode limit of 0\.1 s"):
        cell.step(cell.command)
    referee.close()
    judge = Referee(cell, settings, stop_at_limit=False)  # the bridge node's: judges only
    cell.step(cell.command)
    verdict = judge.verdict("(On peg table)")
    assert not verdict.success and "episode limit" in verdict.reason
    assert verdict.control_steps == 7


def test_referee_settings_errors_name_the_file(tmp_path) -> None:
    from svip.config import ConfigError

    bad = tmp_path / "evaluation.yaml"
    bad.write_text("referee: {episode_limit_s: 0}\n")
    with pytest.raises(ConfigError, match=r"evaluation\.yaml"):
        RefereeSettings.load(str(bad))


# -- whole trials, the simulator's truth unreadable but to the referee -----------------------
TRUTH_READERS = ("svip.evaluation.referee", "svip.cell.env")  # the judge, the sim's bookkeeping


def _caller_module() -> str:
    frame = sys._getframe(3)  # past this function, guard() and the guarded accessor
    return frame.f_globals.get("__name__", "")


@pytest.fixture
def truth_guarded(monkeypatch):
    """The cell's success, reward, best reward and true object poses raise for any reader but
    the referee (and the simulation's own bookkeeping); reads by others are listed."""
    denied: list[str] = []

    def guard(what: str) -> None:
        caller = _caller_module()
        if caller not in TRUTH_READERS:
            denied.append(f"{what} read by {caller}")
            raise AssertionError(f"the simulator's {what} read by {caller}")

    real_reward, real_state = InsertionCell.reward, InsertionCell.object_state

    def reward(self):
        guard("reward")
        return real_reward(self)

    def object_state(self, name):
        guard("true pose")
        return real_state(self, name)

    def get_max(self):
        guard("max reward")
        return self.__dict__["_max_reward"]

    def set_max(self, value):
        self.__dict__["_max_reward"] = value

    def success(self):
        guard("success")
        return self.__dict__["_max_reward"] >= 4

    monkeypatch.setattr(InsertionCell, "reward", reward)
    monkeypatch.setattr(InsertionCell, "object_state", object_state)
    monkeypatch.setattr(InsertionCell, "max_reward", property(get_max, set_max), raising=False)
    monkeypatch.setattr(InsertionCell, "success", property(success))
    return denied


def test_the_guard_stops_a_robot_side_reader(truth_guarded, cell: InsertionCell) -> None:
    cell.reset("id", 0)
    with pytest.raises(AssertionError, match="success read by"):
        _ = cell.success
    assert truth_guarded


@pytest.mark.slow
def test_a_whole_trial_succeeds_with_the_truth_only_the_referees(truth_guarded) -> None:
    """SViP in process (learned models, shipped skill folder) on an unseen xyh-ood placement:
    it perceives, plans, executes, sees the insertion's effect and stops, and the referee alone
    judges it a success."""
    from svip.evaluation.svip_agent import SViPAgent
    from svip.learning.fitting import use_configured_threads
    from svip.learning.skill_models import LearnedSkillModels
    from svip.skills.effects import load_effects
    from svip.skills.registry import find_skills

    use_configured_threads()  # as svip eval: one torch thread (two on two busy cores crawl)
    skills = find_skills()
    learned = LearnedSkillModels.load(skills.get("insert").models_dir)
    effects = load_effects([skills.get("insert").path])
    agent = SViPAgent.from_models(learned, {"insert": learned.policy("insert")}, effects, skills)
    record = agent.run_trial("xyh-ood", 7)
    assert not truth_guarded, truth_guarded
    assert record.success, record.message
    assert record.sequence_length == 7 and record.control_steps > 0
    assert record.plans and record.plans[-1] == record.plan  # every plan, the last one too
    assert record.sim_time == pytest.approx(record.control_steps * 0.02)


def test_the_verdict_line_reports_the_referee_as_evaluation_only():
    from types import SimpleNamespace

    from svip.evaluation.referee import verdict_line

    reply = SimpleNamespace(
        trial_success=False, reason="goal not reached", reward=2, max_reward=3,
        control_steps=410, time=8.2,
    )  # fmt: skip
    line = verdict_line(reply, 12.34)
    assert line.startswith("referee (simulator truth, evaluation only): FAILURE: goal not reached")
    assert "reward 2 (max 3), 410 control steps (8.2 s simulated, 12.3 s wall)" in line


def test_a_handover_the_robot_stops_at_is_watched_for_its_hold() -> None:
    """The handoff counts once its rule held 0.5 s (25 steps). A trial that ends a few steps
    after the right has let go is watched on, the arms holding, until the rule has held that
    long (a success); one that ends while both hands hold the cube is judged as it stands, with
    no step added."""
    from svip.cell.env import Cell
    from svip.demos.scripts import task_script

    cell = Cell(on_limit="clip", task="handoff")
    cell.reset("id", 3)
    actions = task_script("handoff").actions(cell.setup, cell.start_command)
    referee = Referee(cell)
    k = 0
    while not cell.success_steps_pending():  # both hold it, then the right lets go
        cell.step(actions[k])
        k += 1
        assert k < len(actions), "the script never handed the cube over"
    for _ in range(5):
        cell.step(actions[k])
        k += 1
    pending, steps = cell.success_steps_pending(), cell.step_count
    assert 0 < pending <= 20 and not cell.success
    verdict = referee.verdict("(DoneBiOp handoff)")
    assert verdict.success and verdict.goal_holds
    assert verdict.control_steps == steps + pending and cell.success_steps_pending() == 0

    cell.reset("id", 3)
    referee = Referee(cell)
    for action in actions[:300]:  # carried to the meet point, not handed over
        cell.step(action)
    steps = cell.step_count
    verdict = referee.verdict("(DoneBiOp handoff)")
    assert not verdict.success and verdict.control_steps == steps
