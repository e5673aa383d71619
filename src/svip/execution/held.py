"""What the arms hold, by the robot's own account: the grasps its verified picks made.

A camera sees a held object badly: the fingers hide part of it and the box fitted to what is
left can turn a quarter turn or shift by centimetres (under the realistic profile a held
socket's grasp was read 85 degrees and 44 mm off the one it was picked with; the skill's start
check then refused it, and the replan found no grasp to replace it). The pick itself is known
well: the object was seen resting (where perception is good) and the gripper's frame at the
lift comes from forward kinematics of the measured joints. So after a verified pick the object
is taken to move rigidly with the gripper, at that grasp, for as long as perception does not
contradict it: while the gripper stays closed on something, the object's top is not seen more
than `agreement_m` below where the grasp puts it, and its centre is seen within `agreement_m`
plus its half length (across the table) of there. Otherwise (dropped, pulled out of the
fingers, the gripper closed on nothing) the account is dropped and perception stands. An object
hidden from the camera while held is where the grasp puts it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from svip.action_layout import GRIPPER
from svip.cell.kinematics import Pose, gripper_poses
from svip.planning.scene import PerceivedObject, PlanningScene, pose_matrix
from svip.scene_graph.builder import SceneGraphBuilder
from svip.scene_graph.held_account import HeldAccount, HeldAccountSettings, pinched


@dataclass(frozen=True)
class HeldObject:
    """An object one arm holds: the gripper's frame in the object's frame (4x4), and the
    object as it was seen resting before the pick (its cloud, box and height)."""

    grasp: np.ndarray
    model: PerceivedObject

    @classmethod
    def picked(
        cls,
        model: PerceivedObject,
        lift_m: float,
        gripper: Pose,
        pinch_within_deg: float | None = None,
    ) -> HeldObject:
        """The grasp of a pick that lifted `model` (seen resting just before) straight up by
        `lift_m` to where the gripper is now, with the object as the closed fingers leave it
        (svip.scene_graph.held_account.pinched: its axis square to their closing axis, its
        centre between them; `pinch_within_deg`: None, effects.yaml's held_account's). The
        model is moved there, its cloud with it."""
        if pinch_within_deg is None:
            from svip.skills.effects import load_effect_settings

            pinch_within_deg = load_effect_settings().held_account.pinch_within_deg
        if model.pitch:
            # A leaning object keeps its perceived frame, tilted: `pinched` is a rule for an
            # upright frame (its axis squared to the fingers about the vertical)
            lifted = model.pose.copy()
            lifted[2] += lift_m
            return cls(np.linalg.inv(pose_matrix(lifted)) @ gripper.matrix, model)
        gripper7 = np.concatenate([gripper.position, gripper.quaternion])
        centre, yaw = pinched(model.centre, model.yaw, gripper7, pinch_within_deg)
        pose = np.array([*centre, yaw])
        model = replace(model, cloud=model.cloud_at(pose), centre=centre, yaw=yaw)
        lifted = model.pose + np.array([0.0, 0.0, lift_m, 0.0])
        grasp = np.linalg.inv(pose_matrix(lifted)) @ gripper.matrix
        return cls(grasp, model)

    def at(self, gripper: Pose) -> PerceivedObject:
        """The object where this grasp puts it with the gripper at `gripper` (upright: the
        pose keeps the yaw of the object's axis)."""
        T = gripper.matrix @ np.linalg.inv(self.grasp)
        pose = np.array([*T[:3, 3], math.atan2(T[1, 0], T[0, 0])])
        return replace(self.model, cloud=self.model.cloud_at(pose), centre=pose[:3], yaw=pose[3])


class HeldObjects:
    """The executive's account of what each arm holds (arm -> object name and HeldObject),
    and the scene as perceived corrected by it (`apply`)."""

    def __init__(self, agreement_m: float, min_opening: float) -> None:
        if not agreement_m > 0:
            raise ValueError(f"held objects: agreement_m must be positive, got {agreement_m}")
        self.agreement_m = float(agreement_m)
        self.min_opening = float(min_opening)
        self.held: dict[str, tuple[str, HeldObject]] = {}

    def picked(self, arm: str, obj: str, held: HeldObject) -> None:
        self.held = {a: h for a, h in self.held.items() if h[0] != obj}
        self.held[arm] = (obj, held)

    def released(self, arm: str) -> None:
        self.held.pop(arm, None)

    def holding(self, arm: str) -> str | None:
        entry = self.held.get(arm)
        return None if entry is None else entry[0]

    def apply(self, scene: PlanningScene, say: Callable[[str], None] | None = None):
        """`scene` with each held object where its grasp puts it; accounts that perception
        contradicts are dropped (and `say` told why)."""
        if not self.held:
            return scene
        poses = gripper_poses(scene.q)
        objects = dict(scene.objects)
        for arm, (obj, held) in list(self.held.items()):
            if scene.q[GRIPPER[arm]] < self.min_opening:
                self._drop(arm, f"the {arm} gripper closed on nothing: {obj} is not held", say)
                continue
            believed = held.at(poses[arm])
            seen = objects.get(obj)
            # an object perception did not measure in this frame (an earlier measurement
            # stood in, or a fragment that cannot be of it) is as hidden: no sign it fell (a
            # lifted socket's mask bled onto the table behind it, read 11 cm low, ended the
            # account of a socket in the fingers; xy-ood 730015)
            if seen is not None and not seen.unmeasured:
                # fallen: its top seen lower than the grasp puts it (its lowest point would
                # mislead: a mask bled onto the table below gives a held object points there)
                if believed.top - seen.top > self.agreement_m:
                    self._drop(arm, f"{obj} seen {believed.top - seen.top:.2f} m low", say)
                    continue
                # across the table only: perception stands a lifted object's box on the table
                # below its visible top, so its centre's height is not where the object is;
                # and beyond its half length: a box of its known length fitted to the fragment
                # the fingers leave of it can sit at either end (a held peg's, 8.5 cm off
                # under the realistic profile as the policy inserted it)
                off = float(np.linalg.norm(seen.centre[:2] - believed.centre[:2]))
                if off > self.agreement_m + float(believed.half_extents[0]):
                    text = f"{obj} seen {off * 100:.1f} cm from where the {arm} grasp puts it"
                    self._drop(arm, text, say)
                    continue
            objects[obj] = believed
        return replace(scene, objects=objects)

    def account(
        self, scene: PlanningScene, say: Callable[[str], None] | None = None
    ) -> tuple[PlanningScene, dict[str, np.ndarray]]:
        """`apply`, and the held objects' world poses (7,: position, w-first quaternion) by
        their grasps (what a skill's HELD effect is read from, svip.skills.effects)."""
        scene = self.apply(scene, say)
        poses = gripper_poses(scene.q)
        out = {}
        for arm, (obj, held) in self.held.items():
            T = poses[arm].matrix @ np.linalg.inv(held.grasp)
            out[obj] = np.concatenate([T[:3, 3], Pose(T[:3, 3], T[:3, :3]).quaternion])
        return scene, out

    def _drop(self, arm: str, why: str, say) -> None:
        del self.held[arm]
        if say is not None:
            say(f"{why}; taken as perceived")


class WatchedAccount:
    """The held account kept from perception and joints alone, as the scene graph monitor
    keeps it (svip.scene_graph.held_account), for a cell run without an executive's picks
    (`svip eval --skill` from scripted G_pre states). Call it with every perceived scene, in
    time order, from before the grasps on: it returns the scene and the held objects' poses
    (an `svip.execution.cell.Account`)."""

    def __init__(self, settings: HeldAccountSettings) -> None:
        self.builder = SceneGraphBuilder()
        grasp = self.builder.config.grasp
        self.account = HeldAccount(settings, grasp.open_off, grasp.empty_below)
        self._time = -math.inf

    def __call__(self, scene: PlanningScene) -> tuple[PlanningScene, dict[str, np.ndarray]]:
        # the builder needs increasing times; two scenes of one camera frame are 1 ms apart
        self._time = max(float(scene.stamp), self._time + 1e-3)
        obs = scene.observation(self._time)
        return scene, self.account.update(obs, self.builder.update(obs))
