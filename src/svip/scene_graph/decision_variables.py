"""The continuous decision variables of each segment, for the learners (paper Section III-B).

Per pick: the object-centric trajectory tau_o (gripper poses in the object's frame from the start
of the approach through the grasp), the contacting pose g_o (tau_o where the gripper is closest
to the object), the object's frame and its cloud C_o at the start of the pick.
Per bimanual segment: q_pre and q_eff (12 joints: left 6 then right 6) at the start and at the end
of the contact-rich part, the joints over T_pre (start candidates for the validator), and the
grasps the skill ends with (a gripper that holds an object in G_eff and did not in G_pre: the
handoff's taker), in the object's frame over the last frames of T_eff.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from svip.scene_graph.observation import Observation
from svip.scene_graph.poses import (
    box_surface_points,
    make_pose,
    mean_yaw,
    object_pose,
    relative_pose,
    resample_poses,
)
from svip.scene_graph.sequence import (
    PICK,
    BimanualSegment,
    GraphSequence,
    Operation,
    Segmentation,
    SegmentationError,
)
from svip.scene_graph.settings import SceneGraphConfig


@dataclass(frozen=True)
class PickVariables:
    demo: str
    arm: str
    obj: str
    frames: tuple[int, int]  # [start, end) of the samples in tau (before resampling)
    times: np.ndarray  # (K,) resampled times
    tau_object: np.ndarray  # (K, 7) gripper poses in the object's frame
    tau_world: np.ndarray  # (K, 7) the same poses in the world
    grasp: np.ndarray  # (7,) g_o, gripper pose in the object's frame
    object_pose: np.ndarray  # (7,) the object's frame in the world
    cloud: np.ndarray  # (N, 3) C_o in the world, resting and least occluded before the pick


@dataclass(frozen=True)
class BimanualVariables:
    demo: str
    skill: str
    arms: tuple[str, str]
    objects: tuple[str, ...]
    t_pre: tuple[int, int]
    t_mid: tuple[int, int]
    t_eff: tuple[int, int]
    times: tuple[float, float, float, float]  # start of T_pre, start and end of T_mid, end of T_eff
    q_pre: np.ndarray  # (12,)
    q_eff: np.ndarray  # (12,)
    q_pre_window: np.ndarray  # (M, 12) joints over T_pre
    ends_in_contact: bool
    structures: dict[str, list[list[str]]]  # 'pre' / 'mid' / 'eff' -> [parent, child, predicate]
    # "arm/object" -> (7,) the gripper pose in the object's frame at the end of T_eff, for each
    # grasp G_eff has that G_pre does not
    end_grasps: dict[str, np.ndarray] = field(default_factory=dict)


def _gripper_poses(
    seq: GraphSequence, obs: list[Observation], arm: str, frames: range
) -> np.ndarray:
    out = []
    for t in frames:
        p = seq.frames[t].node(arm).position
        if p is None:
            raise SegmentationError(f"gripper '{arm}' never seen up to frame {t}")
        out.append(make_pose(p, obs[t].gripper_quats.get(arm)))
    return np.array(out)


def _resting_frames(seq: GraphSequence, name: str, grasp_frame: int) -> range:
    """The frames before the grasp since the object was last released (held by no gripper)."""
    start = max(0, grasp_frame - 1)
    while start > 0 and not any(
        seq.frames[start - 1].held_by(g.name) == name
        for g in seq.frames[start - 1].nodes_of("gripper")
    ):
        start -= 1
    return range(start, max(start + 1, grasp_frame))


def _least_occluded(obs: list[Observation], name: str, frames: range) -> range | list[int]:
    """The frames of `frames` in which most of the object is seen (the approaching gripper
    hides part of it from a camera above, which would bias its centre and cloud), or
    `frames` when it is never seen."""
    counts = [len(obs[t].object_clouds.get(name, ())) for t in frames]
    best = max(counts, default=0)
    if best == 0:
        return frames
    return [t for t, n in zip(frames, counts, strict=True) if n >= 0.95 * best]


def _object_frame(
    seq: GraphSequence, obs: list[Observation], name: str, frames: range | list[int]
) -> np.ndarray:
    """The (static) object's frame over `frames`: median centre, mean yaw."""
    centres = [obs[t].object_centres.get(name) for t in frames]
    centres = [c for c in centres if c is not None]
    if not centres:
        centres = [seq.frames[frames[0]].node(name).position]
    yaws = [obs[t].object_yaw.get(name) for t in frames]
    yaws = [y for y in yaws if y is not None]
    yaw = mean_yaw(np.array(yaws)) if yaws else 0.0
    return object_pose(np.median(np.array(centres), axis=0), yaw)


def _cloud_near(
    obs: list[Observation], name: str, frame: int, n_points: int, seed: int
) -> np.ndarray:
    """C_o at `frame` (or the nearest frame that has it), subsampled to n_points."""
    order = sorted(range(len(obs)), key=lambda t: abs(t - frame))
    for t in order:
        cloud = obs[t].object_clouds.get(name)
        if cloud is not None and len(cloud):
            break
        half = obs[t].object_half_extents.get(name)
        centre = obs[t].object_centres.get(name)
        if half is not None and centre is not None:
            cloud = box_surface_points(centre, obs[t].object_yaw.get(name), half, 40000)
            break
    else:
        raise SegmentationError(f"no cloud or box of '{name}' in the demonstration")
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(cloud), size=n_points, replace=len(cloud) < n_points)
    return cloud[idx]


def pick_variables(
    demo: str, op: Operation, seq: GraphSequence, obs: list[Observation], cfg: SceneGraphConfig
) -> PickVariables:
    dv = cfg.decision_variables
    arm, name = op.arms[0], op.objects[0]
    grasp_frame = op.end - 1
    frames = range(op.start, min(len(obs), op.end + dv.frames_after_grasp))
    # The object rests from its last release to the grasp: its frame and cloud C_o from the
    # frames where the camera sees most of it (the gripper above it hides part near the grasp).
    seen = _least_occluded(obs, name, _resting_frames(seq, name, grasp_frame))
    frame_o = _object_frame(seq, obs, name, seen)
    world = _gripper_poses(seq, obs, arm, frames)
    local = np.array([relative_pose(frame_o, p) for p in world])
    closest = int(np.argmin(np.linalg.norm(local[:, :3], axis=1)))
    times = np.array([obs[t].time for t in frames])
    grid, tau_object = resample_poses(times, local, dv.trajectory_length)
    _, tau_world = resample_poses(times, world, dv.trajectory_length)
    return PickVariables(
        demo=demo,
        arm=arm,
        obj=name,
        frames=(frames.start, frames.stop),
        times=grid,
        tau_object=tau_object,
        tau_world=tau_world,
        grasp=local[closest],
        object_pose=frame_o,
        cloud=_cloud_near(obs, name, seen[0], dv.cloud_points, dv.seed),
    )


def _structure(graph) -> list[list[str]]:
    return [list(k) for k in sorted(graph.structure())] if graph is not None else []


def _new_grasps(seg: BimanualSegment) -> list[tuple[str, str]]:
    """(arm, object) of every AtGrasp edge of G_eff that G_pre lacks."""
    pre, eff = ({tuple(edge) for edge in _structure(g)} for g in (seg.g_pre, seg.g_eff))
    return sorted((a, o) for a, o, kind in eff - pre if kind == "AtGrasp")


def end_grasps(
    seg: BimanualSegment, seq: GraphSequence, obs: list[Observation], cfg: SceneGraphConfig
) -> dict[str, np.ndarray]:
    """The grasps the skill ends with (see the module docstring). The object's frame and the
    gripper's pose are taken over the last `end_grasp_frames` frames of T_eff, where the taker
    alone holds it; the grasp is their relative pose at the frame the object is seen best."""
    start, stop = seg.t_eff
    stop = min(stop, len(obs))
    frames = range(max(start, stop - cfg.decision_variables.end_grasp_frames), stop)
    out: dict[str, np.ndarray] = {}
    if not len(frames):
        return out
    for arm, name in _new_grasps(seg):
        seen = _least_occluded(obs, name, frames)
        frame_o = _object_frame(seq, obs, name, seen)
        gripper = _gripper_poses(seq, obs, arm, range(seen[-1], seen[-1] + 1))[0]
        out[f"{arm}/{name}"] = relative_pose(frame_o, gripper)
    return out


def bimanual_variables(
    demo: str,
    seg: BimanualSegment,
    obs: list[Observation],
    cfg: SceneGraphConfig,
    seq: GraphSequence | None = None,
) -> BimanualVariables:
    def joints(t: int) -> np.ndarray:
        return obs[t].both_arm_joints(cfg.joints_per_arm, cfg.arm_joints)

    start, end = seg.t_mid
    pre = range(*seg.t_pre)
    window = np.array([joints(t) for t in pre]) if len(pre) else np.zeros((0, 2 * cfg.arm_joints))
    n = len(obs)

    def time_at(t: int) -> float:
        return obs[t].time if t < n else obs[-1].time

    return BimanualVariables(
        demo=demo,
        skill=seg.skill,
        arms=seg.arms,
        objects=seg.objects,
        t_pre=seg.t_pre,
        t_mid=seg.t_mid,
        t_eff=seg.t_eff,
        times=(time_at(seg.t_pre[0]), time_at(start), time_at(end - 1), time_at(seg.t_eff[1] - 1)),
        q_pre=joints(start),
        q_eff=joints(end - 1),
        q_pre_window=window,
        ends_in_contact=seg.ends_in_contact,
        structures={
            "pre": _structure(seg.g_pre),
            "mid": _structure(seg.g_mid),
            "eff": _structure(seg.g_eff),
        },
        end_grasps=end_grasps(seg, seq, obs, cfg) if seq is not None else {},
    )


def decision_variables(
    demo: str,
    seq: GraphSequence,
    segmentation: Segmentation,
    observations: list[Observation],
    config: SceneGraphConfig,
) -> tuple[list[PickVariables], list[BimanualVariables]]:
    """Every pick's and every bimanual segment's decision variables of one demonstration."""
    if len(observations) != len(seq):
        raise SegmentationError(
            f"{demo}: {len(observations)} observations for {len(seq)} scene graphs"
        )
    picks = [
        pick_variables(demo, op, seq, observations, config)
        for op in segmentation.operations
        if op.kind == PICK
    ]
    bimanual = [
        bimanual_variables(demo, s, observations, config, seq) for s in segmentation.bimanual
    ]
    return picks, bimanual
