"""Event-driven scene graph sequences G(D) and their segmentation into operations.

G(D) = Gr(s_0) Gr(s_t1) ...: a new graph at each contact-mode change (a change of
SceneGraph.structure()). `segment` splits a demonstration into unimanual operations
(transit, pick, transfer, place) and bimanual, contact-rich segments (with G_pre, G_mid, G_eff
and the time sets T_pre, T_mid, T_eff).

Definitions (thresholds in config/scene_graph.yaml `segmentation`):
- mid (contact-rich part of a bimanual operation): both grippers hold an object and either the
  held objects touch (Contact), or both hold the same object (a handoff), or the grippers
  coordinate: they approach each other (closing speed, and every moving gripper heading to the
  other). A coordination run joined (gaps up to max_gap_frames) to a contact is one mid.
- pick(h, o): from the frame the gripper comes within approach_radius of o (and stays within it)
  through the first frame of AtGrasp(h, o). Before it, since the arm's previous operation:
  transit(h).
- transfer(h, o): from after the pick to the start of a place or of a bimanual mid.
- place(h, o, region): from the frame the held object comes within approach_radius of where it
  is released through the first frame without the grasp.
- The skeleton lists the operations stage by stage (a stage ends with a bimanual operation),
  within a stage arm by arm (config `arms` order), within an arm in time order. An operation
  still running when the demonstration ends is `incomplete` (not in the skeleton), except a mid
  that runs to the end: a demonstration may end in contact (then T_eff is empty).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from svip.scene_graph.builder import SceneGraphBuilder
from svip.scene_graph.graph import AT_POSE, AT_RELATIVE_POSE, CONTACT, EdgeKey, SceneGraph
from svip.scene_graph.observation import Observation
from svip.scene_graph.settings import CoordinationParams, SceneGraphConfig

TRANSIT, PICK, TRANSFER, PLACE, BIMANUAL = "transit", "pick", "transfer", "place", "bimanual"


class SegmentationError(ValueError):
    """A demonstration that cannot be segmented (empty, out of order, inconsistent)."""


@dataclass(frozen=True)
class GraphEvent:
    """One element of G(D): the graph at a contact-mode change, its frame index and time."""

    index: int
    time: float
    graph: SceneGraph


@dataclass(frozen=True)
class GraphSequence:
    """Every frame's graph (for values at any time) and the event-driven view G(D)."""

    frames: tuple[SceneGraph, ...]
    times: np.ndarray
    events: tuple[GraphEvent, ...] = field(init=False)

    def __post_init__(self) -> None:
        events = []
        previous = None
        for i, g in enumerate(self.frames):
            s = g.structure()
            if s != previous:
                events.append(GraphEvent(i, float(self.times[i]), g))
                previous = s
        object.__setattr__(self, "events", tuple(events))

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def graphs(self) -> tuple[SceneGraph, ...]:
        """G(D) as a list of graphs."""
        return tuple(e.graph for e in self.events)

    def describe(self) -> str:
        """G(D) as text: one line per graph with its frame, time and non-AtConf edges."""
        lines = []
        for k, e in enumerate(self.events):
            edges = ", ".join(x.label for x in e.graph.edges if x.predicate != "AtConf")
            lines.append(f"G{k} frame {e.index} t={e.time:.2f}s: {edges or '(no contacts)'}")
        return "\n".join(lines)

    def intervals(self) -> dict[EdgeKey, list[tuple[int, int]]]:
        """Every edge key -> its [start, end) frame intervals."""
        out: dict[EdgeKey, list[tuple[int, int]]] = {}
        bounds = [e.index for e in self.events] + [len(self.frames)]
        for e, end in zip(self.events, bounds[1:], strict=True):
            for key in e.graph.structure():
                runs = out.setdefault(key, [])
                if runs and runs[-1][1] == e.index:
                    runs[-1] = (runs[-1][0], end)
                else:
                    runs.append((e.index, end))
        return out


def build_sequence(
    observations: list[Observation], builder: SceneGraphBuilder | None = None
) -> GraphSequence:
    """Gr(s_t) of every observation (builder reset first), as a GraphSequence."""
    if len(observations) == 0:
        raise SegmentationError("no observations: the demonstration is empty")
    builder = builder if builder is not None else SceneGraphBuilder()
    builder.reset()
    frames = []
    for i, obs in enumerate(observations):
        try:
            frames.append(builder.update(obs))
        except ValueError as exc:
            raise SegmentationError(f"observation {i} (t={obs.time}): {exc}") from exc
    return GraphSequence(tuple(frames), np.array([o.time for o in observations]))


@dataclass(frozen=True)
class Operation:
    """One operation of a demonstration over frames [start, end)."""

    kind: str
    arms: tuple[str, ...]
    start: int
    end: int
    objects: tuple[str, ...] = ()
    region: str | None = None
    skill: str | None = None

    @property
    def label(self) -> str:
        if self.kind == BIMANUAL:
            return f"{self.skill}({','.join(self.arms)})"
        args = [*self.arms, *self.objects] + ([self.region] if self.region else [])
        return f"{self.kind}({','.join(args)})"

    @property
    def name(self) -> str:
        """The operation's name in a skeleton: the kind, or the skill for a bimanual one."""
        return self.skill if self.kind == BIMANUAL and self.skill else self.kind


@dataclass(frozen=True)
class BimanualSegment:
    """A contact-rich bimanual segment: graphs and time sets (frame ranges [start, end))."""

    skill: str
    arms: tuple[str, str]
    objects: tuple[str, ...]
    t_pre: tuple[int, int]
    t_mid: tuple[int, int]
    t_eff: tuple[int, int]
    g_pre: SceneGraph
    g_mid: SceneGraph
    g_eff: SceneGraph | None
    contact_onset: int | None

    @property
    def ends_in_contact(self) -> bool:
        """The demonstration ends inside the contact-rich part (no G_eff)."""
        return self.g_eff is None


@dataclass(frozen=True)
class Segmentation:
    operations: tuple[Operation, ...]
    bimanual: tuple[BimanualSegment, ...]
    incomplete: tuple[Operation, ...]
    n_frames: int

    def skeleton(self) -> list[str]:
        """Operation labels in skeleton order, e.g. 'pick(left,socket)'."""
        return [op.label for op in self.operations]

    def names(self) -> list[str]:
        """Operation names in skeleton order, e.g. 'transit', 'pick', ..., 'insert'."""
        return [op.name for op in self.operations]


# -- frame-level signals ------------------------------------------------------------------------
def _forward_filled(values: list[np.ndarray | None]) -> np.ndarray:
    out = np.full((len(values), 3), np.nan)
    last = None
    for i, v in enumerate(values):
        last = v if v is not None else last
        if last is not None:
            out[i] = last
    first = next((i for i, v in enumerate(values) if v is not None), None)
    if first is not None:
        out[:first] = out[first]
    return out


def _node_positions(seq: GraphSequence, name: str) -> np.ndarray:
    values = []
    for g in seq.frames:
        try:
            values.append(g.node(name).position)
        except KeyError:
            values.append(None)
    return _forward_filled(values)


def _smoothed(points: np.ndarray, half: int) -> np.ndarray:
    """Centred moving average over 2 * half + 1 frames (shorter at the ends)."""
    n = len(points)
    csum = np.concatenate([np.zeros((1, points.shape[1])), np.cumsum(points, axis=0)])
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + half + 1, 0, n)
    return (csum[hi] - csum[lo]) / (hi - lo)[:, None]


def approach_flags(
    left: np.ndarray, right: np.ndarray, times: np.ndarray, params: CoordinationParams
) -> np.ndarray:
    """Per frame: the grippers approach each other. Positions are first averaged over the
    window, velocities then taken across it (noise on p_H averages out)."""
    n = len(times)
    half = max(1, params.velocity_window_frames // 2)
    left, right = _smoothed(left, half), _smoothed(right, half)
    i0 = np.clip(np.arange(n) - half, 0, n - 1)
    i1 = np.clip(np.arange(n) + half, 0, n - 1)
    dt = times[i1] - times[i0]
    ok_dt = dt > 0
    dt = np.where(ok_dt, dt, 1.0)[:, None]
    v_l, v_r = (left[i1] - left[i0]) / dt, (right[i1] - right[i0]) / dt
    gap0 = np.linalg.norm(right[i0] - left[i0], axis=1)
    gap1 = np.linalg.norm(right[i1] - left[i1], axis=1)
    closing = (gap0 - gap1) / dt[:, 0]
    between = right - left
    u = between / np.maximum(np.linalg.norm(between, axis=1, keepdims=True), 1e-9)
    flags = ok_dt & (closing >= params.min_closing_speed_mps)
    for v, direction in ((v_l, u), (v_r, -u)):
        speed = np.linalg.norm(v, axis=1)
        cosine = np.sum(v * direction, axis=1) / np.maximum(speed, 1e-9)
        flags &= (speed <= params.min_speed_mps) | (cosine >= params.min_cosine)
    return flags & np.all(np.isfinite(left), axis=1) & np.all(np.isfinite(right), axis=1)


def _runs(flags: np.ndarray, max_gap: int) -> list[tuple[int, int]]:
    """[start, end) runs of True, gaps of at most max_gap frames bridged."""
    runs: list[tuple[int, int]] = []
    for i in np.flatnonzero(flags):
        if runs and i - runs[-1][1] <= max_gap:
            runs[-1] = (runs[-1][0], int(i) + 1)
        else:
            runs.append((int(i), int(i) + 1))
    return runs


def _mode_run(seq: GraphSequence, frame: int) -> tuple[int, int]:
    """The [start, end) frames around `frame` with the same structure."""
    s = seq.frames[frame].structure()
    start = frame
    while start > 0 and seq.frames[start - 1].structure() == s:
        start -= 1
    end = frame + 1
    while end < len(seq) and seq.frames[end].structure() == s:
        end += 1
    return start, end


class _Segmenter:
    def __init__(self, seq: GraphSequence, config: SceneGraphConfig) -> None:
        self.seq, self.cfg = seq, config
        self.n = len(seq)
        self.arms = config.arms
        self.held = {a: [g.held_by(a) for g in seq.frames] for a in self.arms}
        self.gripper_p = {a: _node_positions(seq, a) for a in self.arms}
        self._object_p: dict[str, np.ndarray] = {}

    def object_p(self, name: str) -> np.ndarray:
        if name not in self._object_p:
            self._object_p[name] = _node_positions(self.seq, name)
        return self._object_p[name]

    # -- bimanual ---------------------------------------------------------------------------
    def _rich(self) -> np.ndarray:
        left, right = self.arms
        rich = np.zeros(self.n, dtype=bool)
        for t, g in enumerate(self.seq.frames):
            a, b = self.held[left][t], self.held[right][t]
            if a is None or b is None:
                continue
            pair = tuple(sorted((a, b)))
            rich[t] = a == b or g.edge(pair[0], pair[1], CONTACT) is not None
        return rich

    def bimanual_windows(self) -> tuple[list[tuple[int, int, bool]], tuple[int, int] | None]:
        """Complete mid windows (start, end, has_contact) and an unfinished one, if any."""
        left, right = self.arms
        both = np.array(
            [
                self.held[left][t] is not None and self.held[right][t] is not None
                for t in range(self.n)
            ]
        )
        rich = self._rich()
        params = self.cfg.segmentation.coordination
        approach = both & approach_flags(
            self.gripper_p[left], self.gripper_p[right], self.seq.times, params
        )
        # the velocity window is cut short at the end: a run that gets this close to the end
        # may still be going on
        end_margin = params.velocity_window_frames // 2 + params.max_gap_frames
        windows, unfinished = [], None
        for start, end in _runs(rich | approach, params.max_gap_frames):
            end = self._trim_to_both(start, end, both)
            if rich[start:end].any():
                windows.append((start, end, True))
            elif end >= self.n - end_margin:
                if end - start >= params.min_frames:
                    unfinished = (start, self.n)
            elif end - start >= params.min_frames:
                windows.append((start, end, False))
        return windows, unfinished

    @staticmethod
    def _trim_to_both(start: int, end: int, both: np.ndarray) -> int:
        while end > start and not both[end - 1]:
            end -= 1
        return end

    def bimanual_segment(self, k: int, window: tuple[int, int, bool]) -> BimanualSegment:
        start, end, has_contact = window
        names = self.cfg.segmentation.bimanual_names
        skill = names[k] if k < len(names) else f"biop{k}"
        left, right = self.arms
        frames = self.seq.frames
        if start > 0:
            pre_start, _ = _mode_run(self.seq, start - 1)
            g_pre = frames[start - 1]
        else:
            pre_start, g_pre = 0, frames[0]
        rich = self._rich()
        onset = next((t for t in range(start, end) if rich[t]), None) if has_contact else None
        g_mid = frames[onset if onset is not None else start]
        if end < self.n:
            _, eff_end = _mode_run(self.seq, end)
            g_eff, t_eff = frames[end], (end, eff_end)
        else:
            g_eff, t_eff = None, (self.n, self.n)
        objects = tuple(
            dict.fromkeys(
                o for o in (self.held[left][start], self.held[right][start]) if o is not None
            )
        )
        return BimanualSegment(
            skill=skill,
            arms=(left, right),
            objects=objects,
            t_pre=(pre_start, start),
            t_mid=(start, end),
            t_eff=t_eff,
            g_pre=g_pre,
            g_mid=g_mid,
            g_eff=g_eff,
            contact_onset=onset,
        )

    # -- unimanual --------------------------------------------------------------------------
    def _approach_start(self, arm: str, name: str, t_event: int, lower: int) -> int:
        """Earliest frame >= lower from which the gripper stays within the approach radius."""
        radius = self.cfg.segmentation.approach_radius_m
        g, o = self.gripper_p[arm], self.object_p(name)
        t = t_event
        while t - 1 >= lower and np.linalg.norm(g[t - 1] - o[t - 1]) < radius:
            t -= 1
        return t

    def _place_start(self, name: str, t_release: int, lower: int) -> int:
        radius = self.cfg.segmentation.approach_radius_m
        o = self.object_p(name)
        target = o[min(t_release, self.n - 1)]
        t = t_release
        while t - 1 >= lower and np.linalg.norm(o[t - 1] - target) < radius:
            t -= 1
        return t

    def _release_region(self, name: str, t: int) -> str | None:
        """The region the object rests on at or just after its release."""
        for g in self.seq.frames[t : t + 2 * self.cfg.dwell_frames + 1]:
            for e in g.edges:
                if e.child == name and e.predicate in (AT_POSE, AT_RELATIVE_POSE):
                    return e.parent
        return None

    def arm_operations(self, arm: str, s: int, e: int) -> tuple[list[Operation], Operation | None]:
        """Operations of one arm in the free stretch [s, e); the trailing unfinished one."""
        held = self.held[arm]
        ops: list[Operation] = []
        cursor = s
        t = s
        while t < e:
            current = held[t]
            t1 = t
            while t1 < e and held[t1] == current:
                t1 += 1
            if t1 >= e:  # the stretch ends in this state
                kind = TRANSIT if current is None else TRANSFER
                objs = () if current is None else (current,)
                op = Operation(kind, (arm,), cursor, e, objs)
                if e < self.n:
                    if cursor < e:
                        ops.append(op)
                    return ops, None
                return ops, (op if cursor < e else None)
            if current is None:  # a grasp at t1
                name = held[t1]
                t_a = self._approach_start(arm, name, t1, cursor)
                if cursor < t_a:
                    ops.append(Operation(TRANSIT, (arm,), cursor, t_a))
                ops.append(Operation(PICK, (arm,), t_a, t1 + 1, (name,)))
            else:  # a release (or a change of object) at t1
                t_p = max(self._place_start(current, t1, cursor), cursor)
                if cursor < t_p:
                    ops.append(Operation(TRANSFER, (arm,), cursor, t_p, (current,)))
                region = self._release_region(current, t1)
                ops.append(Operation(PLACE, (arm,), t_p, t1 + 1, (current,), region))
            cursor = t1 + 1
            t = t1
        return ops, None


def segment(
    sequence: GraphSequence,
    observations: list[Observation] | None = None,
    config: SceneGraphConfig | None = None,
) -> Segmentation:
    """Split a demonstration into operations (see the module docstring for the definitions).

    `observations` are only checked against the sequence (every value the segmentation needs is
    in the sequence's graphs, which carry p_H, p_O and the joints of each frame).
    """
    from svip.scene_graph.settings import load_scene_graph_config

    cfg = config if config is not None else load_scene_graph_config()
    if len(sequence) == 0:
        raise SegmentationError("empty scene graph sequence")
    if observations is not None and len(observations) != len(sequence):
        raise SegmentationError(
            f"{len(observations)} observations for a sequence of {len(sequence)} graphs"
        )
    sg = _Segmenter(sequence, cfg)
    windows, unfinished = sg.bimanual_windows()
    segments = [sg.bimanual_segment(k, w) for k, w in enumerate(windows)]
    operations: list[Operation] = []
    incomplete: list[Operation] = []
    stage_start = 0
    for seg_ in segments:
        operations += _stage(sg, stage_start, seg_.t_mid[0], incomplete)
        operations.append(
            Operation(
                BIMANUAL, seg_.arms, seg_.t_mid[0], seg_.t_mid[1], seg_.objects, skill=seg_.skill
            )
        )
        stage_start = seg_.t_mid[1]
    stage_end = unfinished[0] if unfinished else sg.n
    if stage_start < sg.n:
        operations += _stage(sg, stage_start, stage_end, incomplete)
    if unfinished:
        k = len(segments)
        names = cfg.segmentation.bimanual_names
        skill = names[k] if k < len(names) else f"biop{k}"
        incomplete.append(
            Operation(BIMANUAL, tuple(cfg.arms), unfinished[0], unfinished[1], skill=skill)
        )
    return Segmentation(tuple(operations), tuple(segments), tuple(incomplete), sg.n)


def _stage(sg: _Segmenter, s: int, e: int, incomplete: list[Operation]) -> list[Operation]:
    ops: list[Operation] = []
    for arm in sg.arms:
        arm_ops, unfinished = sg.arm_operations(arm, s, e)
        ops += arm_ops
        if unfinished is not None:
            incomplete.append(unfinished)
    return ops
