"""Where held objects are by the robot's own account, read from a stream of observations and
their scene graphs: the grasp is fixed when a gripper takes an object, and from then on the
object moves rigidly with the gripper (forward kinematics of the measured joints).

Why: a camera sees a held object badly. A held peg shows a top camera a fragment a few
pixels wide between the fingers and the socket's rim, and a box of known length fitted to what
a segmenter leaves of it can sit anywhere along its axis; the object at rest, before the
gripper came near, is seen well, and the gripper's pose at the grasp is known exactly
(docs/decisions.md, "The insertion's effect is read from the held account"). `svip segment`
reads a skill's effect from the demonstrations through this account and the scene graph
monitor checks it through the same one, so that both read the same quantity
(svip.skills.effects).

The grasp is the gripper's pose in the object's frame when the AtGrasp edge appears, with the
object's frame the median of its last `rest_frames` resting views in which no gripper centre
was within `clear_m` of it (a gripper closing over an object hides part of it), pinched (see
below). Perception can still say that the object has fallen: where the median height of its
seen points lies more than `agreement_m` below the bottom of the box the account puts it in,
the account is dropped until the object is grasped again. The account ends when the gripper
opens (its opening from the joints above `release_opening`, the scene graph's AtGrasp off
threshold), when it closes past every object's width (below `empty_opening`, the scene graph's
`empty_below`: the fingers met on nothing) or when another gripper takes the object; not when
the AtGrasp edge alone goes (under the realistic profile a held peg's perceived box strayed from
the fingers far enough to turn it off while the gripper held on).

The fingers then say more than the resting view: a parallel gripper closing level on an
object centres it between its fingers and turns its axis square to their closing axis, where
a resting view had put it several millimetres aside and degrees turned (docs/decisions.md, "A
grasp is where the closed fingers put the object"). So the grasp takes the object's axis and
its centre across from the gripper (`pinched`), its position along the axis and its height
from the resting views, where the closing axis lies within `pinch_within_deg` of level and of
square to the object's axis as seen (farther off, the fingers did not close across it).

What perception cannot tell, and so the account does not check: whether a held object moved
in the fingers by a centimetre or two. Under the realistic profile a held object's mask bleeds
onto the gripper above it (most of a lifted socket's points can lie on the gripper),
perception keeps a stale measurement while a mask is ruled out, and a box of known length
fitted to a fragment, or a cloud completed over its hidden part, sits anywhere along its axis
(docs/decisions.md, "The insertion's effect is read from the held account").
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from svip.scene_graph.graph import AT_GRASP, AT_POSE, AT_RELATIVE_POSE, Edge, SceneGraph
from svip.scene_graph.held_state import AccountState
from svip.scene_graph.observation import Observation
from svip.scene_graph.poses import (
    compose,
    invert,
    make_pose,
    mean_yaw,
    object_pose,
    quat_rotate,
    relative_pose,
)


@dataclass(frozen=True)
class HeldAccountSettings:
    """effects.yaml `held_account`: see the module docstring."""

    clear_m: float = 0.10
    rest_frames: int = 5
    agreement_m: float = 0.05
    pinch_within_deg: float = 30.0

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], where: str) -> HeldAccountSettings:
        try:
            settings = cls(
                float(raw["clear_m"]),
                int(raw["rest_frames"]),
                float(raw["agreement_m"]),
                float(raw["pinch_within_deg"]),
            )
        except KeyError as exc:
            raise ValueError(f"{where}: held_account: missing key {exc}") from exc
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: held_account: {exc}") from exc
        if not (settings.clear_m > 0 and settings.agreement_m > 0 and settings.rest_frames >= 1):
            raise ValueError(
                f"{where}: held_account: clear_m and agreement_m must be > 0, rest_frames >= 1"
            )
        if not 0 <= settings.pinch_within_deg < 90:
            raise ValueError(f"{where}: held_account: pinch_within_deg must be in [0, 90)")
        return settings


def pinched(
    centre: np.ndarray, yaw: float, gripper: np.ndarray, within_deg: float
) -> tuple[np.ndarray, float]:
    """An object's frame (centre, yaw) seen resting, as the fingers of `gripper` (its pose (7,):
    position, w-first quaternion; the fingers close along its y axis) leave it once closed on
    it: its axis square to the closing axis (the turn nearest its seen yaw, so that its
    direction stays) and its centre on the gripper's along the closing axis; its position along
    its axis and its height as seen. As seen where the closing axis is more than `within_deg`
    off level or off square to the seen axis (see the module docstring)."""
    closing = quat_rotate(np.asarray(gripper[3:], dtype=float), np.array([0.0, 1.0, 0.0]))
    level = math.hypot(closing[0], closing[1])
    limit = math.radians(within_deg)
    if level < 1e-9 or math.atan2(abs(closing[2]), level) > limit:
        return np.asarray(centre, dtype=float), float(yaw)
    across = closing[:2] / level
    square = math.atan2(across[1], across[0]) + math.pi / 2
    turn = (square - yaw + math.pi / 2) % math.pi - math.pi / 2  # in [-pi/2, pi/2)
    if abs(turn) > limit:
        return np.asarray(centre, dtype=float), float(yaw)
    out = np.array(centre, dtype=float)
    out[:2] += float(np.dot(np.asarray(gripper[:2], dtype=float) - out[:2], across)) * across
    return out, float(yaw + turn)


@dataclass(frozen=True)
class _Grasp:
    arm: str
    grasp: np.ndarray  # (7,) the gripper's pose in the object's frame
    half: np.ndarray  # (3,) the box seen at rest (half extents: along its axis, across, z)
    fixed: int = 0  # the account's count of grasps fixed when this one was (tells two apart)


class HeldAccount:
    """The held objects' poses by the grasp fixed at their pick (see the module docstring).

    `update(obs, graph)` takes every observation in time order with the graph the scene graph
    builder made of it and returns object -> world pose (7,) of the objects held now; `why`
    says for each object without an account why (no resting view before the grasp, fallen).
    `state()` and `restore()` carry the account across a restart of its keeper
    (svip.scene_graph.held_state); `revision` counts the changes of what a restart needs.
    """

    def __init__(
        self,
        settings: HeldAccountSettings | None = None,
        release_opening: float = 0.93,
        empty_opening: float = 0.0,
    ) -> None:
        self.settings = settings if settings is not None else HeldAccountSettings()
        self.release_opening = float(release_opening)
        # fingers closed below this hold nothing (scene_graph.yaml grasp.empty_below): a grasp
        # that closed on nothing, or whose object slipped out, has no account
        self.empty_opening = float(empty_opening)
        self.reset()

    def reset(self) -> None:
        self._rest: dict[str, deque[tuple[np.ndarray, float, np.ndarray]]] = {}
        self._grasps: dict[str, _Grasp] = {}
        self._fallen: set[str] = set()  # dropped while still grasped: no account until let go
        # objects with resting views that a gripper is near: their views stay as they are until
        # the pick fixes the grasp from them
        self._near: set[str] = set()
        self.why: dict[str, str] = {}
        self._fixes = 0
        self.revision = getattr(self, "revision", -1) + 1
        self._key = self._what_restarts_need()

    def state(self) -> AccountState:
        """What the account needs to go on (its grasps, the objects seen fallen, its resting
        views), for svip.scene_graph.held_state."""
        return AccountState(
            {n: (e.arm, e.grasp.copy(), e.half.copy()) for n, e in self._grasps.items()},
            frozenset(self._fallen),
            {n: tuple((c.copy(), y, h.copy()) for c, y, h in v) for n, v in self._rest.items()},
        )

    def restore(self, state: AccountState) -> None:
        """Go on from a saved `state` (of the same episode): what this account holds now is
        replaced by it."""
        self.reset()
        for name, (arm, grasp, half) in state.grasps.items():
            self._fixes += 1
            self._grasps[name] = _Grasp(
                arm, np.array(grasp, float), np.array(half, float), self._fixes
            )
        self._fallen = set(state.fallen)
        for name, views in state.rest.items():
            kept = deque(maxlen=self.settings.rest_frames)
            kept.extend((np.array(c, float), float(y), np.array(h, float)) for c, y, h in views)
            self._rest[name] = kept
        self._changed()

    def _what_restarts_need(self) -> tuple:
        grasps = tuple(sorted((n, e.arm, e.fixed) for n, e in self._grasps.items()))
        return grasps, frozenset(self._fallen), frozenset(self._near & self._rest.keys())

    def _changed(self) -> None:
        key = self._what_restarts_need()
        if key != self._key:
            self._key = key
            self.revision += 1

    def update(self, obs: Observation, graph: SceneGraph) -> dict[str, np.ndarray]:
        edges = {e.child: e.parent for e in graph.edges_of(AT_GRASP)}
        resting = {e.child for e in graph.edges if e.predicate in (AT_POSE, AT_RELATIVE_POSE)}
        for name, entry in list(self._grasps.items()):
            opening = obs.gripper_openings.get(entry.arm)
            released = opening is not None and not (
                self.empty_opening <= opening <= self.release_opening
            )
            if released or edges.get(name, entry.arm) != entry.arm:
                del self._grasps[name]
        # held: by the AtGrasp edges, and by the accounts that stand without one
        held = {**edges, **{n: e.arm for n, e in self._grasps.items()}}
        self._fallen &= set(held)
        for name in set(self.why) - set(held):
            del self.why[name]
        self._remember_rest(obs, held, resting)
        poses: dict[str, np.ndarray] = {}
        for name, arm in held.items():
            gripper = self._gripper(obs, arm)
            if gripper is None or name in self._fallen:
                continue
            if name not in self._grasps and not self._fix(name, arm, gripper):
                continue
            entry = self._grasps[name]
            pose = compose(gripper, invert(entry.grasp))
            if self._fell(obs, name, pose, entry):
                continue
            poses[name] = pose
        self._changed()
        return poses

    def grasps(self) -> dict[str, tuple[str, np.ndarray]]:
        """object -> (arm, the gripper's pose (7,) in the object's frame) of the grasps the
        account stands for now (after the last `update`)."""
        return {n: (e.arm, e.grasp.copy()) for n, e in self._grasps.items()}

    # -- the parts ----------------------------------------------------------------------------
    @staticmethod
    def _gripper(obs: Observation, arm: str) -> np.ndarray | None:
        centre, quat = obs.gripper_centres.get(arm), obs.gripper_quats.get(arm)
        return None if centre is None or quat is None else make_pose(centre, quat)

    def _remember_rest(self, obs: Observation, held: dict[str, str], resting: set[str]) -> None:
        """Resting views of objects no gripper is near: (centre, yaw, half extents)."""
        grippers = [c for c in obs.gripper_centres.values() if c is not None]
        for name in obs.object_names():
            centre, yaw = obs.object_centres.get(name), obs.object_yaw.get(name)
            half = obs.object_half_extents.get(name)
            if centre is None or yaw is None or half is None:
                continue
            if name in held or name not in resting:
                continue
            if any(np.linalg.norm(centre - g) < self.settings.clear_m for g in grippers):
                if name in self._rest:
                    self._near.add(name)
                continue
            self._near.discard(name)
            views = self._rest.setdefault(name, deque(maxlen=self.settings.rest_frames))
            views.append((np.asarray(centre, dtype=float), float(yaw), np.asarray(half, float)))

    def _fix(self, name: str, arm: str, gripper: np.ndarray) -> bool:
        views = self._rest.pop(name, None)  # picked: its resting views are of the old place
        if not views:
            self.why[name] = f"{name} was not seen resting clear of the grippers before the grasp"
            return False
        centre = np.median([v[0] for v in views], axis=0)
        yaw = mean_yaw(np.array([v[1] for v in views]))
        centre, yaw = pinched(centre, yaw, gripper, self.settings.pinch_within_deg)
        half = np.median([v[2] for v in views], axis=0)
        self._fixes += 1
        grasp = relative_pose(object_pose(centre, yaw), gripper)
        self._grasps[name] = _Grasp(arm, grasp, half, self._fixes)
        self.why.pop(name, None)
        return True

    def _fell(self, obs: Observation, name: str, pose: np.ndarray, entry: _Grasp) -> bool:
        cloud = obs.object_clouds.get(name)
        if cloud is None or not len(cloud) or obs.object_centres.get(name) is None:
            return False  # not seen in this frame: nothing says otherwise
        low = float(pose[2]) - float(entry.half[2]) - float(np.median(cloud[:, 2]))
        if low <= self.settings.agreement_m:
            return False
        del self._grasps[name]
        self._fallen.add(name)
        self.why[name] = f"{name} seen {low * 100:.1f} cm below where the {entry.arm} grasp puts it"
        return True


def held_graph(graph: SceneGraph, grasps: Mapping[str, tuple[str, np.ndarray]]) -> SceneGraph:
    """The graph with the grasps of a held account (`HeldAccount.grasps`) that it lacks: an
    object the account holds is AtGrasp of its arm (the account's grasp as the edge's pose) and
    rests on nothing, unless the graph has it or that arm holding something. The account stands
    while the gripper that took the object stays closed on something (its opening, from the
    joints) and perception has not seen the object fallen; the builder's AtGrasp also goes when
    the object's perceived box strays from the fingers, as under the realistic profile it does
    while they hold on (a lifted peg's stand-in left where it rested, a box of known length
    fitted to a fragment)."""
    held = {e.child: e.parent for e in graph.edges_of(AT_GRASP)}
    arms = set(held.values())
    missing = {n: g for n, g in grasps.items() if n not in held and g[0] not in arms}
    if not missing:
        return graph
    edges = [
        e
        for e in graph.edges
        if not (e.child in missing and e.predicate in (AT_POSE, AT_RELATIVE_POSE))
    ]
    edges += [Edge(arm, n, AT_GRASP, pose=np.asarray(g, float)) for n, (arm, g) in missing.items()]
    return SceneGraph(graph.nodes, tuple(edges), stamp=graph.stamp)
