"""A grasp-change skill's taker comes to the object as the giver holds it (svip.execution.
executive.taker_shift, Executive._place_takers): its planned start is sampled relative to the
giver's gripper, so the taker is moved by how far the giver's held account puts the object from
where the demonstrations held it (docs/decisions.md, "The handoff's taker comes to the cube as
held")."""

from __future__ import annotations

import numpy as np

from svip.action_layout import ARM_JOINTS
from svip.cell.kinematics import Pose, arm_kinematics, gripper_poses
from svip.execution.executive import taker_shift
from svip.planning.skill_grasps import SkillGrasps, held_object
from svip.primitives import shifted_path
from svip.skills.registry import find_skills


def _handoff_grasps() -> SkillGrasps:
    from svip.planning.skill_grasps import GraspTolerance

    return SkillGrasps.read(find_skills().get("handoff").grasps, GraspTolerance(2.0, 0.008))


def _cube_in(pose: Pose, giver: Pose, grasp: np.ndarray) -> np.ndarray:
    """The held cube's centre in `pose`'s frame, the giver holding it at `grasp`."""
    T = giver.matrix @ np.linalg.inv(grasp)
    return pose.rotation.T @ (T[:3, 3] - pose.position)


def _deeper(grasp: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """`grasp` with the object's centre moved by `offset` in the gripper's frame."""
    held = np.linalg.inv(grasp)
    held[:3, 3] += offset
    return np.linalg.inv(held)


def test_the_taker_is_placed_where_the_cube_is_held_not_where_the_giver_is() -> None:
    """The scripted handover's start (id 7000, step 335: the taker's open fingers around the
    cube), with the giver's account holding the cube 7 mm deeper along its axis and 3 mm
    higher than the skill's typical demonstrated grasp (dev seed id 7016 had it 7 mm deeper
    in truth). The old rule left the taker at its planned start: the cube then sits 7.6 mm
    from where the demonstrations had it in the taker's fingers. Moved by taker_shift, it sits
    there to a millimetre; an offset across the giver's closing axis moves nothing (closed
    fingers centre the cube there)."""
    from svip.cell.bridge import CellBridge
    from svip.commands.eval_skill import reach_g_pre

    bridge = CellBridge("id", 7000, on_limit="clip", task="handoff")
    try:
        reach_g_pre(bridge, 335)
        q = bridge.joint_positions()
    finally:
        bridge.close()
    poses = gripper_poses(q)
    giver, taker = poses["right"], poses["left"]
    typical = _handoff_grasps().typical("handoff", "right", "cube")
    held = _deeper(typical, np.array([-0.007, 0.0, 0.003]))
    demonstrated = _cube_in(taker, giver, typical)

    old = _cube_in(taker, giver, held)  # the taker at its planned start
    assert np.linalg.norm(old - demonstrated) > 0.007

    shift = taker_shift(giver, held, typical)
    path = shifted_path("left", q[ARM_JOINTS["left"]], shift)
    moved = arm_kinematics("left").fk(path[-1])
    assert np.linalg.norm(_cube_in(moved, giver, held) - demonstrated) < 0.001
    # straight: every pose on the way on the line from the start, the rotation kept
    for joints in path:
        pose = arm_kinematics("left").fk(joints)
        off = pose.position - taker.position
        along = float(off @ shift) / float(shift @ shift)
        assert np.linalg.norm(off - along * shift) < 0.001
        assert np.allclose(pose.rotation, taker.rotation, atol=0.01)

    across = _deeper(typical, np.array([0.0, 0.004, 0.0]))
    assert np.linalg.norm(taker_shift(giver, across, typical)) < 1e-9
    assert np.allclose(held_object(across)[0][[0, 2]], held_object(typical)[0][[0, 2]])


def test_the_executive_moves_the_waiting_taker_to_the_cube_as_held() -> None:
    """The executive at the handoff's start (the scripted handover's, id 7000 step 335), its
    account of the giver's grasp putting the cube 7 mm deeper and 3 mm higher than the typical
    demonstrated grasp: before the policy runs, the left arm moves straight so that the cube,
    where the account puts it, sits in its fingers as demonstrated (to the arm's tracking);
    the cube the giver really holds stays where it was in its fingers (read from the
    simulator, by the test only). With the old rule the taker did not move (7.6 mm off)."""
    from svip.cell.bridge import CellBridge
    from svip.commands.eval_skill import reach_g_pre
    from svip.execution.cell import InProcessCell
    from svip.execution.executive import Executive
    from svip.execution.held import HeldObject
    from svip.planning.assembly import PlannerSources, build_planner
    from svip.planning.tamp import LEARNED_SKILL, PlanStep
    from svip.primitives import timed
    from svip.skills.effects import load_effects

    planner = build_planner(PlannerSources(skills=("handoff",)))
    effect = load_effects([find_skills().get("handoff").path])["handoff"]
    bridge = CellBridge("id", 7000, on_limit="clip", task="handoff")
    try:
        cell = InProcessCell(bridge)
        resting = cell.observe()[0].objects["cube"]  # seen on the table before the pick
        reach_g_pre(bridge, 335)
        executive = Executive(planner, cell, {}, effects={"handoff": effect})
        # the taker commanded to its start (the plan's ?q_left) and settled there
        planned = cell.joint_positions()[ARM_JOINTS["left"]].copy()
        executive._run("left", timed(np.vstack([planned] * 2), 1.0, executive._velocity()))
        for _ in range(50):
            bridge.step()
        q = cell.joint_positions()
        giver, taker = gripper_poses(q)["right"], gripper_poses(q)["left"]
        typical = planner.skill_grasps.typical("handoff", "right", "cube")
        held = _deeper(typical, np.array([-0.007, 0.0, 0.003]))
        executive.holding.picked("right", "cube", HeldObject(held, resting))

        def cube_in_giver() -> np.ndarray:
            pose = gripper_poses(cell.joint_positions())["right"]
            return pose.rotation.T @ (bridge.cell.object_state("cube").position - pose.position)

        before = cube_in_giver()
        demonstrated = _cube_in(taker, giver, typical)
        assert np.linalg.norm(_cube_in(taker, giver, held) - demonstrated) > 0.007
        step = PlanStep(LEARNED_SKILL, "handoff", {}, {"?q_left": planned})
        executive._place_takers(step, effect)
        now = gripper_poses(cell.joint_positions())
        assert np.linalg.norm(_cube_in(now["left"], now["right"], held) - demonstrated) < 0.002
        assert np.linalg.norm(cube_in_giver() - before) < 0.003, (before, cube_in_giver())
    finally:
        bridge.close()
