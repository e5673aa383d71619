"""The executive on the simulated cell: plan from the perceived scene, run the steps (motion
primitives and the shipped insertion policy), notice a failed step and replan from the scene
as it then is."""

from __future__ import annotations

import contextlib
from dataclasses import replace

import numpy as np
import pytest
from recorded_demos import segmented_skills

from svip.cell.bridge import CellBridge
from svip.cell.kinematics import gripper_poses
from svip.cell.setups import ObjectPose
from svip.execution.cell import InProcessCell
from svip.execution.executive import Executive
from svip.learning.skill_models import LearnedSkillModels
from svip.planning.demonstration_models import DemonstrationModels
from svip.planning.tamp import SViPPlanner, load_domain
from svip.skills.effects import load_effects
from svip.skills.registry import find_skills


@contextlib.contextmanager
def executive_on_a_cell(executive_parts):
    """An executive on an in-process cell of `id` seed 0, and the cell's bridge (closed after)."""
    planner, policies, effects = executive_parts
    bridge = CellBridge("id", 0, on_limit="clip")
    try:
        cell = InProcessCell(bridge)
        yield bridge, cell, Executive(planner, cell, policies, effects=effects)
    finally:
        bridge.close()


class SlippingCell(InProcessCell):
    """The simulated cell, where `obj` slips out of the gripper once, right after it was
    first lifted: it lands back on the table, 3 cm aside (an injected grasp failure)."""

    def __init__(self, bridge: CellBridge, obj: str) -> None:
        super().__init__(bridge)
        self.obj = obj
        self.slipped_at: np.ndarray | None = None

    def run_trajectory(self, arm, trajectory) -> None:
        super().run_trajectory(arm, trajectory)
        cell = self.bridge.cell
        lifted = cell.data.body(self.obj).xpos[2] > 0.04
        if self.slipped_at is None and lifted:
            x, y = cell.data.body(self.obj).xpos[:2]
            cell._place_object(self.obj, ObjectPose(float(x), float(y) + 0.03))
            cell.data.qvel[:] = 0.0
            for _ in range(25):  # let it settle on the table
                self.bridge.step()
            self.slipped_at = cell.data.body(self.obj).xpos.copy()


@pytest.fixture(scope="module")
def executive_parts(tmp_path_factory):
    skills = segmented_skills(tmp_path_factory.getbasetemp(), 2)
    planner = SViPPlanner(load_domain(skills), DemonstrationModels.load(skills))
    # the shipped skill folder's policy and effect (a planner of a bare domain has no folders)
    shipped = find_skills().get("insert")
    models = LearnedSkillModels.load(shipped.models_dir)
    return planner, {"insert": models.policy("insert")}, load_effects([shipped.path])


def test_a_slipped_grasp_is_noticed_and_the_object_picked_again(executive_parts) -> None:
    planner, policies, effects = executive_parts
    bridge = CellBridge("id", 0, on_limit="clip")
    try:
        cell = SlippingCell(bridge, "peg")
        events: list[str] = []
        executive = Executive(planner, cell, policies, on_event=events.append, effects=effects)
        result = executive.run(seed=0)
        # the executive's own account of what it holds (its picks and the joints) puts each
        # held object where the simulator has it (read here by the test, never by the robot)
        grippers = gripper_poses(cell.joint_positions())
        account = {
            obj: held.at(grippers[arm]).centre
            for arm, (obj, held) in executive.holding.held.items()
        }
        truth = {obj: bridge.cell.data.body(obj).xpos.copy() for obj in account}
    finally:
        bridge.close()
    assert sorted(account) == ["peg", "socket"], (account, events)
    for obj in account:
        assert np.linalg.norm(account[obj] - truth[obj]) < 0.015, (obj, account[obj], truth[obj])
    assert cell.slipped_at is not None and cell.slipped_at[2] < 0.03  # it did slip
    failed = [e for e in events if e.startswith("step failed")]
    assert failed and "peg" in failed[0], events
    assert result.replans >= 1 and len(result.plans) >= 2
    assert "pick(right,peg)" in result.plans[1].skeleton()  # the peg is picked again
    assert result.success, result.message


class HidingCell(InProcessCell):
    """The simulated cell, where `obj` is not seen while it rests on the table with a
    gripper within `near_m` of it (an injected occlusion: the arm over it hides it, as the
    handoff's cube was unseen as half its picks began)."""

    def __init__(self, bridge: CellBridge, obj: str, near_m: float = 0.15) -> None:
        super().__init__(bridge)
        self.obj, self.near_m = obj, near_m
        self.hidden = 0

    def observe(self):
        scene, seen = super().observe()
        at = self.bridge.cell.data.body(self.obj).xpos
        grippers = gripper_poses(scene.q).values()
        near = any(np.linalg.norm(g.position - at) < self.near_m for g in grippers)
        if at[2] < 0.03 and near and self.obj in scene.objects:
            objects = {n: o for n, o in scene.objects.items() if n != self.obj}
            scene = replace(scene, objects=objects)
            self.hidden += 1
        return scene, seen


class PickedPeg(Exception):
    pass


def test_a_pick_fixes_its_grasp_on_the_last_resting_view(executive_parts) -> None:
    """The peg unseen as its pick begins (the gripper over it) still gets a held account,
    fixed from where it was last seen resting before anything moved it, and that account puts
    the lifted peg where the simulator has it (read by the test only). Taken from the view at
    the pick, there was no account at all."""
    planner, policies, effects = executive_parts
    bridge = CellBridge("id", 0, on_limit="clip")
    try:
        cell = HidingCell(bridge, "peg")
        executive = Executive(planner, cell, policies, effects=effects)
        picked: dict = {}
        pick = executive._pick

        def recorded(step) -> None:
            pick(step)
            if step.arguments["?o"] == "peg":
                held = executive.holding.held.get(step.arm)
                grippers = gripper_poses(cell.joint_positions())
                picked["account"] = None if held is None else held[1].at(grippers[step.arm])
                picked["truth"] = bridge.cell.data.body("peg").xpos.copy()
                raise PickedPeg  # the test ends the run here

        executive._pick = recorded
        with contextlib.suppress(PickedPeg):
            executive.run(seed=0)
    finally:
        bridge.close()
    assert cell.hidden > 0  # the peg was hidden at its pick
    assert picked.get("account") is not None, picked
    off = np.linalg.norm(picked["account"].centre - picked["truth"])
    assert off < 0.015, (picked["account"].centre, picked["truth"])


def test_an_arm_in_the_others_way_is_moved_aside_and_brought_back(executive_parts) -> None:
    """The left gripper waits over the middle of the table (a plan moved it there first); the
    right arm is sent to the same spot: the left arm moves to its start pose first, the right
    one gets there, and the left one returns before its own next step."""
    from svip.action_layout import ARM_JOINTS
    from svip.cell.cell_config import cell_config
    from svip.cell.kinematics import Pose, arm_kinematics, top_down_rotation
    from svip.planning.tamp import MOTION_PRIMITIVE, PlanStep

    planner, policies, effects = executive_parts
    bridge = CellBridge("id", 0, on_limit="clip")
    try:
        cell = InProcessCell(bridge)
        executive = Executive(planner, cell, policies, effects=effects)
        spot = Pose(np.array([0.0, 0.5, 0.14]), top_down_rotation(0.0))
        goals = {}
        for arm in ("left", "right"):
            solved = arm_kinematics(arm).ik(spot, cell.joint_positions()[ARM_JOINTS[arm]])
            assert solved.success
            goals[arm] = solved.q
        executive._move("left", goals["left"], {}, 1.0)
        with pytest.raises(Exception, match="no motion"):  # blocked where the left arm is
            executive._move("right", goals["right"], {}, 1.0, make_way=False)
        executive._move("right", goals["right"], {}, 1.0)
        q = cell.joint_positions()
        assert np.allclose(q[ARM_JOINTS["right"]], goals["right"], atol=0.02)
        assert np.allclose(q[ARM_JOINTS["left"]], cell_config().start_arm, atol=0.02)
        assert "left" in executive.displaced
        # a learned skill starts with both arms at its switching condition: the left cannot
        # come back past the right, and the right is not moved aside for it (it is where the
        # skill starts); the step fails, and the executive would replan
        from svip.execution.executive import StepFailed
        from svip.planning.tamp import LEARNED_SKILL

        skill = PlanStep(LEARNED_SKILL, "insert", {"?h1": "left", "?h2": "right"}, {})
        with pytest.raises(StepFailed, match="no motion"):
            executive._return_displaced(skill)
        assert np.allclose(cell.joint_positions()[ARM_JOINTS["right"]], goals["right"], atol=0.02)
        assert not executive.displaced
        # the right arm leaves; the left one's next step (here a transit) plans from where
        # it is; a learned skill would first bring it back to where the plan had it
        executive._move("right", np.asarray(cell_config().start_arm), {}, 1.0)
        step = PlanStep(MOTION_PRIMITIVE, "transit", {"?h": "left"}, {"?q2": goals["left"]})
        executive.displaced["left"] = np.asarray(cell_config().start_arm)
        executive.execute(step, 0)
        assert not executive.displaced
        assert np.allclose(cell.joint_positions()[ARM_JOINTS["left"]], goals["left"], atol=0.02)
    finally:
        bridge.close()


def test_an_arm_lagging_its_command_moves_on_from_where_it_is(executive_parts) -> None:
    """An arm held back by a contact (here: commanded 0.15 rad further in its forearm roll, the
    arm kept where it was: a blocked arm's command runs ahead of it) would start its next motion
    with a jump the cell refuses; the executive brings the command onto the arm first."""
    from svip.action_layout import ARM_JOINTS
    from svip.cell.cell_config import cell_config

    with executive_on_a_cell(executive_parts) as (bridge, cell, executive):
        env = bridge.cell
        held_at = env.data.qpos.copy()
        ahead = env.command
        ahead[3] += 0.15
        bridge.commands.mux.set_action(ahead)  # as a held-back arm leaves it, unchecked
        for _ in range(3):  # the cell moves a command by one step's velocity limit at most
            bridge.step()
            env.data.qpos[:] = held_at  # ... and the arm does not follow it
            env.data.qvel[:] = 0.0
        lag = bridge.cell.command - bridge.joint_positions()
        assert abs(lag[3]) > 0.1
        goal = np.asarray(cell_config().start_arm, dtype=np.float64)
        goal[0] += 0.3
        executive._move("left", goal, {}, 1.0)
        assert np.allclose(cell.joint_positions()[ARM_JOINTS["left"]], goal, atol=0.02)


def test_an_arm_pushed_past_its_joint_range_fails_the_step_not_the_trial(executive_parts) -> None:
    """A contact can push a joint past its range (MuJoCo's limits are soft): here the right
    wrist_angle put 0.08 rad past its upper end, where the arm's own links hold it. The command
    hold before a motion went to the measured joints, a trajectory outside the range that the
    cell refused with a ValueError no step caught: the trial crashed (tilted handoff, dev seed
    7003, the last session, in a place). The hold now stops at the range's end, and the motion
    from an arm still past it fails the step (StepFailed: the executive replans)."""
    from svip.action_layout import ARM_JOINTS
    from svip.cell.cell_config import cell_config
    from svip.execution.executive import StepFailed
    from svip.primitives import timed

    with executive_on_a_cell(executive_parts) as (bridge, cell, executive):
        env = bridge.cell
        wrist = env.model.joint("vx300s_right/wrist_angle")
        upper, k = float(wrist.range[1]), ARM_JOINTS["right"].start + 4
        start = bridge.joint_positions()[ARM_JOINTS["right"]]
        bent = start.copy()
        bent[4] = upper - 0.03  # commanded near the range's end
        velocity = np.asarray(cell_config().velocity_limits)
        cell.run_trajectory("right", timed(np.vstack([start, bent]), 1.0, velocity, 0.5))
        for _ in range(3):  # pushed past it while the command stays
            env.data.qpos[wrist.qposadr[0]] = upper + 0.08
            env.data.qvel[:] = 0.0
            bridge.step()
        assert bridge.joint_positions()[k] > upper + 0.02  # past the trajectories' slack
        with pytest.raises(StepFailed):
            executive._move("right", start, {}, 1.0)
        assert env.command[k] <= upper + 1e-9  # the hold stopped at the range's end


def test_a_goal_of_placements_of_different_objects_is_planned_by_agenda() -> None:
    from svip.execution.executive import goal_agenda

    bins = "(and (In corner_bin cube) (In corner_bin cube_2) (On cube_3 table))"
    assert goal_agenda(bins, 3) == (
        "(In corner_bin cube)",
        "(In corner_bin cube_2)",
        "(On cube_3 table)",
    )
    assert goal_agenda(bins, 4) is None  # fewer placements than the agenda asks for
    # anything but placements of different objects is planned whole (a skill's effect, a
    # negative literal, one object twice)
    assert goal_agenda("(and (DoneBiOp handoff) (DoneBiOp insert) (In bin cube))", 3) is None
    assert goal_agenda("(and (In bin cube) (not (On peg table)) (In bin peg))", 3) is None
    assert goal_agenda("(and (In bin cube) (On cube table) (In bin peg))", 3) is None
    assert goal_agenda("(In bin cube)", 1) is None


def test_after_a_failed_step_the_empty_arms_go_to_their_start_poses(executive_parts) -> None:
    """Before a replan the arms that hold nothing go to their start poses, grippers open (the
    plan's motions start from where the arms are: a failed handoff left the taker beside the
    giver, and no path out was found); an arm at its start pose is left alone."""
    from svip.action_layout import ARM_JOINTS, GRIPPER
    from svip.cell.cell_config import cell_config
    from svip.cell.kinematics import Pose, arm_kinematics, top_down_rotation

    planner, policies, effects = executive_parts
    bridge = CellBridge("id", 0, on_limit="clip")
    try:
        cell = InProcessCell(bridge)
        events: list[str] = []
        executive = Executive(planner, cell, policies, on_event=events.append, effects=effects)
        start = np.asarray(cell_config().start_arm, dtype=np.float64)
        executive._clear_empty_arms()
        assert events == []  # both at their start poses already: nothing moves
        spot = Pose(np.array([0.0, 0.5, 0.16]), top_down_rotation(0.0))
        solved = arm_kinematics("left").ik(spot, cell.joint_positions()[ARM_JOINTS["left"]])
        assert solved.success
        executive._move("left", solved.q, {}, 0.3)  # the gripper half closed, over the table
        assert np.max(np.abs(cell.joint_positions()[ARM_JOINTS["left"]] - start)) > 0.3
        executive._clear_empty_arms()
        q = cell.joint_positions()
        assert np.allclose(q[ARM_JOINTS["left"]], start, atol=0.02), events
        assert q[GRIPPER["left"]] > 0.9  # opened on the way
        assert "the left arm, empty, goes to its start pose" in events
        assert not any("right" in e for e in events)
    finally:
        bridge.close()


def test_a_taker_returns_into_a_handoff_start_along_its_gripper_axis(executive_parts) -> None:
    """The handoff's demonstrated start has the cube the right gripper holds inside the left's
    open fingers. A left arm moved out of the way returns there by a motion to skill_approach
    back along its gripper's axis and then straight along it, as the demonstrations' taker
    comes in: the last part of its way lies on the axis, and the cube stays where it sat in the
    giver's fingers (read here from the simulator, by the test only). A planned motion into
    that start ended in any direction and pushed the cube 1.8-2.5 cm along the giver's pads."""
    from svip.action_layout import ARM_JOINTS
    from svip.cell.cell_config import cell_config
    from svip.cell.kinematics import arm_kinematics
    from svip.commands.eval_skill import reach_g_pre
    from svip.planning.tamp import LEARNED_SKILL, PlanStep

    planner, policies, _ = executive_parts
    bridge = CellBridge("id", 7000, on_limit="clip", task="handoff")
    try:
        # the scripted handover where the taker has come in around the cube, not yet closing
        reach_g_pre(bridge, 335)
        cell = InProcessCell(bridge)
        executive = Executive(planner, cell, policies, effects={})
        distance = executive.settings.skill_approach
        assert distance > 0
        target = cell.joint_positions()[ARM_JOINTS["left"]].copy()

        def cube_in_giver() -> np.ndarray:
            giver = gripper_poses(cell.joint_positions())["right"]
            cube = bridge.cell.object_state("cube").position
            return giver.rotation.T @ (cube - giver.position)

        before = cube_in_giver()
        assert executive._go_home("left", np.asarray(cell_config().start_arm))
        executive.displaced["left"] = target
        runs: list = []
        run_trajectory = cell.run_trajectory

        def recorded(arm, trajectory) -> None:
            runs.append((arm, trajectory))
            run_trajectory(arm, trajectory)

        cell.run_trajectory = recorded
        skill = PlanStep(LEARNED_SKILL, "handoff", {"?h1": "left", "?h2": "right"}, {})
        executive._return_displaced(skill)
        q = cell.joint_positions()
        assert np.allclose(q[ARM_JOINTS["left"]], target, atol=0.02)
        kin = arm_kinematics("left")
        goal = kin.fk(target)
        arm, last = runs[-1]
        assert arm == "left"
        for joints in last.positions[:, :6]:
            off = kin.fk(joints).position - goal.position
            along = -float(off @ goal.rotation[:, 0])  # behind the goal along the axis
            if along < distance - 0.005:  # within the straight part
                assert np.linalg.norm(off + along * goal.rotation[:, 0]) < 0.003, off
        assert np.linalg.norm(cube_in_giver() - before) < 0.004, (before, cube_in_giver())
    finally:
        bridge.close()


def test_a_taker_closed_on_nothing_once_the_handoff_was_seen_fails_the_skill(
    executive_parts,
) -> None:
    """After a grasp-change effect is seen and the giver let go, the taker must still hold
    something: in the scripted handover the left gripper holds the cube (the skill stays
    done); backed off and closed on nothing, it reads below grasp_min_opening, and the skill
    is not done and the step fails (the executive would replan)."""
    from svip.action_layout import ARM_JOINTS, GRIPPER
    from svip.cell.cell_config import cell_config
    from svip.commands.eval_skill import reach_g_pre
    from svip.execution.executive import StepFailed
    from svip.primitives import timed

    planner, policies, _ = executive_parts
    effect = load_effects([find_skills().get("handoff").path])["handoff"]
    bridge = CellBridge("id", 7000, on_limit="clip", task="handoff")
    try:
        reach_g_pre(bridge, 400)  # the scripted handover done: the left holds the cube
        cell = InProcessCell(bridge)
        executive = Executive(planner, cell, policies, effects={"handoff": effect})
        executive.done.add("handoff")
        executive._check_taken("handoff", effect)
        assert "handoff" in executive.done
        assert executive._go_home("left", np.asarray(cell_config().start_arm))
        q = cell.joint_positions()
        closing = timed(
            np.vstack([q[ARM_JOINTS["left"]]] * 2),
            np.array([min(1.0, q[GRIPPER["left"]]), 0.0]),
            executive._velocity(),
        )
        executive._run("left", closing)
        for _ in range(100):  # the fingers follow their command with a lag: until they meet
            if cell.joint_positions()[GRIPPER["left"]] < executive.settings.grasp_min_opening:
                break
            bridge.step()
        with pytest.raises(StepFailed, match="closed on nothing"):
            executive._check_taken("handoff", effect)
        assert "handoff" not in executive.done
    finally:
        bridge.close()
