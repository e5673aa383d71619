"""Gr(s_t): scene graphs from perception output only (p_O, p_H, openings, clouds, joints).

Stateful: every predicate goes through a Latch (separate on / off thresholds and a dwell of N
frames), so call `update` once per observation, in time order, and `reset` between
demonstrations. Where an object or a gripper is not seen for a frame, its last seen values are
used and its predicates hold their state.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from svip.scene_graph.graph import (
    AT_CONF,
    AT_GRASP,
    AT_POSE,
    AT_RELATIVE_POSE,
    CONTACT,
    Edge,
    GraphNode,
    SceneGraph,
)
from svip.scene_graph.hysteresis import Latch, band
from svip.scene_graph.observation import Observation
from svip.scene_graph.poses import (
    box_surface_points,
    compose,
    invert,
    make_pose,
    object_pose,
    point_box_distance,
    relative_pose,
    yaw_of,
)
from svip.scene_graph.settings import Region, SceneGraphConfig, load_scene_graph_config


@dataclass
class _ObjectView:
    """The last seen state of an object."""

    centre: np.ndarray
    yaw: float | None = None
    half_extents: np.ndarray | None = None
    cloud_offsets: np.ndarray | None = None  # last cloud, relative to the centre it was seen at
    first_half_height: float | None = None  # box half height when first seen (at rest)
    model_half: np.ndarray | None = None  # largest box seen so far (x, y; z when first seen)
    fresh: bool = True  # seen in the current observation

    @property
    def pose(self) -> np.ndarray:
        return object_pose(self.centre, self.yaw)

    @property
    def cloud(self) -> np.ndarray | None:
        """The last cloud, moved with the centre since (clouds may come less often)."""
        return None if self.cloud_offsets is None else self.cloud_offsets + self.centre

    def see(
        self,
        centre: np.ndarray,
        yaw: float | None,
        half: np.ndarray | None,
        cloud: np.ndarray | None,
    ) -> None:
        self.centre, self.yaw = centre, yaw if yaw is not None else self.yaw
        self.fresh = True
        if half is not None:
            self.half_extents = half
            if self.first_half_height is None:
                self.first_half_height = float(half[2])
            model = half.copy() if self.model_half is None else np.maximum(self.model_half, half)
            model[2] = min(model[2], self.first_half_height)
            self.model_half = model
        if cloud is not None and len(cloud):
            self.cloud_offsets = cloud - centre

    def carried(self, world: np.ndarray) -> None:
        """Not seen, but held: the object moved with its gripper to pose `world`."""
        yaw = yaw_of(world[3:])
        if self.cloud_offsets is not None and self.yaw is not None:
            d = yaw - self.yaw
            c, s_ = np.cos(d), np.sin(d)
            rot = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
            self.cloud_offsets = self.cloud_offsets @ rot.T
        self.centre, self.yaw = world[:3].copy(), yaw

    def bottom(self) -> float:
        """Lowest point: the cloud's minimum z or the box bottom, whichever is lower. The box's
        half height is capped at the one first seen (a held or lifted object's box can reach
        down to the table)."""
        estimates = []
        cloud = self.cloud
        if cloud is not None:
            estimates.append(float(cloud[:, 2].min()))
        if self.half_extents is not None:
            half = float(self.half_extents[2])
            if self.first_half_height is not None:
                half = min(half, self.first_half_height)
            estimates.append(float(self.centre[2]) - half)
        return min(estimates) if estimates else float(self.centre[2])

    def points(self, per_m2: float) -> np.ndarray:
        cloud = self.cloud
        if cloud is not None:
            return cloud
        if self.half_extents is not None:
            return box_surface_points(self.centre, self.yaw, self.half_extents, per_m2)
        return self.centre[None, :]

    def reach_box(self) -> np.ndarray:
        """Half extents of where the object may be: the seen box grown, axis by axis, by what
        it lacks of the largest box seen (a gripper over an object hides part of it)."""
        assert self.half_extents is not None
        if self.model_half is None:
            return self.half_extents
        return self.half_extents + np.maximum(self.model_half - self.half_extents, 0.0) * 2

    def distance_to(self, point: np.ndarray) -> float:
        """Smallest of: nearest cloud point, the fitted box; the centre when neither is known."""
        estimates = []
        cloud = self.cloud
        if cloud is not None:
            estimates.append(float(np.min(np.linalg.norm(cloud - point, axis=1))))
        if self.half_extents is not None:
            estimates.append(point_box_distance(point, self.centre, self.yaw, self.reach_box()))
        if not estimates:
            estimates.append(float(np.linalg.norm(self.centre - point)))
        return min(estimates)


@dataclass
class _GripperView:
    centre: np.ndarray | None = None
    opening: float | None = None
    quat: np.ndarray | None = None
    fresh: bool = False  # centre and opening both given in the current observation

    @property
    def pose(self) -> np.ndarray:
        assert self.centre is not None
        return make_pose(self.centre, self.quat)


def cloud_gap(a: np.ndarray, b: np.ndarray, give_up_beyond: float) -> float:
    """Smallest distance between two point sets; inf when their boxes are farther apart than
    `give_up_beyond` (no need to look closer)."""
    lo = np.maximum(a.min(axis=0), b.min(axis=0))
    hi = np.minimum(a.max(axis=0), b.max(axis=0))
    if np.linalg.norm(np.maximum(lo - hi, 0.0)) > give_up_beyond:
        return float("inf")
    small, large = (a, b) if len(a) <= len(b) else (b, a)
    distances, _ = cKDTree(large).query(small, k=1)
    return float(np.min(distances))


class SceneGraphBuilder:
    """Builds one SceneGraph per Observation, with hysteresis on every edge."""

    def __init__(self, config: SceneGraphConfig | None = None) -> None:
        self.config = config if config is not None else load_scene_graph_config()
        cfg = self.config
        self.table = Region(cfg.table_name, 0.0, 0.0, cfg.table_height, 1e9, 1e9)
        self.regions: tuple[Region, ...] = tuple(cfg.regions)
        names = [cfg.table_name, *(r.name for r in self.regions), *cfg.arms]
        if len(set(names)) != len(names):
            raise ValueError(f"scene graph: region and arm names must be distinct, got {names}")
        self.reset()

    def reset(self) -> None:
        """Forget everything: call between demonstrations."""
        self._objects: dict[str, _ObjectView] = {}
        self._grippers: dict[str, _GripperView] = {a: _GripperView() for a in self.config.arms}
        self._grasp: dict[tuple[str, str], Latch] = {}
        self._rest: dict[str, Latch] = {}
        self._support: dict[str, Region] = {}
        self._contact: dict[tuple[str, str], Latch] = {}
        self._held: dict[str, tuple[str, np.ndarray]] = {}  # object -> (gripper, g)
        self._armed: dict[str, bool] = dict.fromkeys(self.config.arms, True)
        self._last_time: float | None = None

    # -- perception memory ------------------------------------------------------------------
    def _remember(self, obs: Observation) -> None:
        for arm in self.config.arms:
            g = self._grippers[arm]
            centre = obs.gripper_centres.get(arm)
            if centre is not None:
                g.centre = centre
                quat = obs.gripper_quats.get(arm)
                g.quat = quat if quat is not None else g.quat
            opening = obs.gripper_openings.get(arm)
            if opening is not None:
                g.opening = opening
                if opening > self.config.grasp.open_off:
                    self._armed[arm] = True
            g.fresh = centre is not None and opening is not None
        for view in self._objects.values():
            view.fresh = False
        for name in obs.object_names():
            centre = obs.object_centres.get(name)
            view = self._objects.get(name)
            if centre is None:
                continue
            if view is None:
                view = self._objects[name] = _ObjectView(centre)
            view.see(
                centre,
                obs.object_yaw.get(name),
                obs.object_half_extents.get(name),
                obs.object_clouds.get(name),
            )
        for name, view in self._objects.items():
            if not view.fresh:
                self._believe(name, view)

    def _believe(self, name: str, view: _ObjectView) -> None:
        """An object not seen this step: a held one moves with its gripper (known from the
        joints), a resting one stays where it rests; both then count as seen."""
        held = self._held.get(name)
        if held is not None:
            gripper = self._grippers[held[0]]
            if gripper.fresh:
                view.carried(compose(gripper.pose, invert(held[1])))
                view.fresh = True
        elif self._rest.get(name) is not None and self._rest[name].state:
            view.fresh = True

    def _read(self, table: dict, key: object, raw: bool | None, fresh: bool = True) -> bool:
        """Feed a raw reading to the latch of `key`; a new latch starts in the state it reads
        (the first observation of a thing sets its state without waiting for the dwell).
        A reading from stale data (`fresh` False: an object not seen in this observation) does
        not count towards the dwell."""
        latch = table.get(key)
        if latch is None:
            latch = table[key] = Latch(self.config.dwell_frames, state=bool(raw))
            return latch.state
        return latch.update(raw) if fresh else latch.state

    # -- predicates -------------------------------------------------------------------------
    def _grasp_reading(self, arm: str, name: str) -> bool | None:
        g, view, th = self._grippers[arm], self._objects[name], self.config.grasp
        if g.centre is None or g.opening is None:
            return None
        if g.opening < th.empty_below:
            return False  # closed past every object's width: the fingers met on nothing
        distance = view.distance_to(g.centre)
        closed = band(g.opening, th.close_on, th.open_off)
        near = band(distance, th.distance_on_m, th.distance_off_m)
        if closed is False or near is False:
            return False
        if closed and near:
            return True
        return None

    def _update_grasps(self) -> dict[str, str]:
        """Latch every (gripper, object) pair; gripper -> the object it holds (one at most)."""
        held: dict[str, str] = {}
        for arm in self.config.arms:
            on = []
            for name in self._objects:
                fresh = self._objects[name].fresh and self._grippers[arm].fresh
                reading = self._grasp_reading(arm, name)
                latch = self._grasp.get((arm, name))
                if reading and latch is not None and not latch.state and not self._armed[arm]:
                    reading = None  # a closed gripper grasps nothing new before it opens
                if self._read(self._grasp, (arm, name), reading, fresh):
                    on.append(name)
            if on:
                g = self._grippers[arm].centre
                held[arm] = min(on, key=lambda n: self._objects[n].distance_to(g))
                self._armed[arm] = False
        return held

    def _support_of(self, name: str) -> Region:
        """The region under the object: a named region containing its centre, else the table."""
        view, margin = self._objects[name], self.config.rest.region_margin_m
        current = self._support.get(name)
        if current is not None and current.contains_xy(view.centre, margin + 0.01):
            return current
        inside = [r for r in self.regions if r.contains_xy(view.centre, margin)]
        return min(inside, key=lambda r: r.half_x * r.half_y) if inside else self.table

    def _update_rest(self, grasped: set[str]) -> dict[str, Region]:
        """object -> the region it rests on (resting and not grasped)."""
        resting: dict[str, Region] = {}
        th = self.config.rest
        for name, view in self._objects.items():
            region = self._support_of(name)
            height = view.bottom() - region.z
            reading = band(height, th.height_on_m, th.height_off_m)
            if not self._read(self._rest, name, reading, view.fresh):
                self._support.pop(name, None)
                continue
            self._support.setdefault(name, region)
            if name not in grasped:
                resting[name] = self._support[name]
        return resting

    def _update_contacts(self) -> list[tuple[str, str]]:
        th = self.config.contact
        names = sorted(self._objects)
        points = {n: self._objects[n].points(th.box_points_per_m2) for n in names}
        touching = []
        for a, b in itertools.combinations(names, 2):
            gap = cloud_gap(points[a], points[b], give_up_beyond=th.distance_off_m)
            fresh = self._objects[a].fresh and self._objects[b].fresh
            reading = band(gap, th.distance_on_m, th.distance_off_m)
            if self._read(self._contact, (a, b), reading, fresh):
                touching.append((a, b))
        return touching

    # -- the graph --------------------------------------------------------------------------
    def _nodes(self) -> list[GraphNode]:
        nodes = [GraphNode(self.table.name, "region", np.array([0.0, 0.0, self.table.z]))]
        nodes += [GraphNode(r.name, "region", r.centre) for r in self.regions]
        nodes += [GraphNode(a, "gripper", self._grippers[a].centre) for a in self.config.arms]
        nodes += [GraphNode(n, "object", v.centre) for n, v in sorted(self._objects.items())]
        return nodes

    def _edges(
        self,
        obs: Observation,
        held: dict[str, str],
        resting: dict[str, Region],
        touching: list[tuple[str, str]],
    ) -> list[Edge]:
        cfg = self.config
        edges = [
            Edge(
                cfg.table_name,
                arm,
                AT_CONF,
                configuration=obs.arm_joints(i, cfg.joints_per_arm, cfg.arm_joints),
            )
            for i, arm in enumerate(cfg.arms)
        ]
        for arm, name in held.items():
            g = relative_pose(self._objects[name].pose, self._grippers[arm].pose)
            edges.append(Edge(arm, name, AT_GRASP, pose=g))
        for name, region in resting.items():
            pose = self._objects[name].pose
            if region.name == cfg.table_name:
                edges.append(Edge(region.name, name, AT_POSE, pose=pose))
            else:
                rel = relative_pose(make_pose(region.centre), pose)
                edges.append(Edge(region.name, name, AT_RELATIVE_POSE, pose=rel))
        for a, b in touching:
            rel = relative_pose(self._objects[a].pose, self._objects[b].pose)
            edges.append(Edge(a, b, CONTACT, pose=rel))
        return edges

    def update(self, obs: Observation) -> SceneGraph:
        """The scene graph at this observation (call once per step, in time order)."""
        if self._last_time is not None and obs.time <= self._last_time:
            raise ValueError(
                f"observations must come in increasing time: {obs.time} after {self._last_time}"
            )
        self._last_time = obs.time
        self._remember(obs)
        held = self._update_grasps()
        resting = self._update_rest(set(held.values()))
        touching = self._update_contacts()
        edges = self._edges(obs, held, resting, touching)
        self._held = {e.child: (e.parent, e.pose) for e in edges if e.predicate == AT_GRASP}
        return SceneGraph(tuple(self._nodes()), tuple(edges), stamp=obs.time)
