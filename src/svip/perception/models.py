"""Known object models, and the box of an object that something nearer partly hides.

The cell knows its objects' sizes (the MJCF's boxes, in perception.yaml's `clouds.models`). When
an arm hides one end of an object, the visible points give a box that is too short and off
centre, and a principal axis tilted by the occluder's outline. `fit_model_footprint` instead
places the object's known footprint where it agrees with the image: every visible object point
inside it, and no surface seen through it (a camera ray that reaches a surface below the
object's top at a point of the footprint would have met the object first). Under the occluder
there is no such evidence, so the footprint extends there. `complete_cloud` then adds points on
the model's top face where the camera could not see it, so that everything fitted to the cloud
later (grasp frames, collision boxes) sees the whole object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class ObjectModel:
    """A box-shaped object: half-extents along its long axis, across it, and up."""

    half_extents: tuple[float, float, float]

    def __post_init__(self) -> None:
        h = self.half_extents
        if len(h) != 3 or min(h) <= 0 or h[0] < h[1]:
            raise ValueError(
                f"object model half_extents must be 3 positive sizes, the first (its long "
                f"axis) at least the second, got {h}"
            )

    @property
    def footprint(self) -> tuple[float, float]:
        """Full length and width in the xy plane."""
        return 2 * self.half_extents[0], 2 * self.half_extents[1]


@dataclass(frozen=True)
class CompletionParams:
    """How partly hidden objects are fitted with their models (`clouds.completion`)."""

    enabled: bool = True
    # A box shorter (or narrower) than its model by this much is refitted with the model.
    min_shortfall_m: float = 0.01
    # Visible object points may lie this far outside the footprint (pixel size, side faces).
    inside_tolerance_m: float = 0.002
    # A surface seen this far inside the footprint contradicts it.
    free_tolerance_m: float = 0.001
    # A surface lower than the object's top by this much is seen past the object.
    free_margin_m: float = 0.005
    search_step_m: float = 0.001
    # Every yaw is tried in coarse steps, then the best ones in fine steps.
    coarse_yaw_step_rad: float = 0.02
    yaw_step_rad: float = 0.005
    # The fit is kept when at most this fraction of the evidence disagrees with it.
    max_disagreement: float = 0.03
    # Visible points topped lower than the model's top (its height above the table) by more
    # than this are not its top face, and are not completed: a lifted socket's mask bled onto
    # the table behind it, a fragment 1.5 cm high (2.8 cm below the socket's top), was
    # completed to the whole socket lying there (see measure_hidden_object). Not less: a
    # socket held just off the table, its top under the fingers, shows points 1.5 cm below
    # its top, and its box must be the model's for its grasp to be read.
    max_top_drop_m: float = 0.02

    def __post_init__(self) -> None:
        for name in ("search_step_m", "yaw_step_rad", "coarse_yaw_step_rad"):
            if getattr(self, name) <= 0:
                raise ValueError(f"clouds.completion.{name} must be > 0")
        if self.min_shortfall_m < 0:
            raise ValueError("clouds.completion.min_shortfall_m must be >= 0")
        if not 0 <= self.max_disagreement < 1:
            raise ValueError("clouds.completion.max_disagreement must be in [0, 1)")
        if not self.max_top_drop_m > 0:
            raise ValueError("clouds.completion.max_top_drop_m must be > 0")

    @classmethod
    def from_mapping(cls, m: dict[str, Any]) -> CompletionParams:
        default = cls()
        known = {f: getattr(default, f) for f in default.__dataclass_fields__}
        unknown = sorted(set(m) - set(known))
        if unknown:
            raise ValueError(f"clouds.completion: unknown settings {unknown}")
        return cls(**{k: type(known[k])(v) for k, v in m.items()})


@dataclass(frozen=True)
class Footprint:
    """The model's footprint placed in the world: centre (x, y), yaw, and its disagreement."""

    centre_xy: np.ndarray
    yaw: float
    disagreement: float  # fraction of the evidence that contradicts it


def needs_model(half_extents: np.ndarray, model: ObjectModel, params: CompletionParams) -> bool:
    """Whether the visible box falls short of the model along its length or width."""
    short = np.asarray(model.half_extents[:2]) - np.asarray(half_extents[:2])
    return bool(np.any(2 * short >= params.min_shortfall_m))


def free_space_samples(
    free_points: np.ndarray, camera_position: np.ndarray, top_z: float, bottom_z: float
) -> np.ndarray:
    """Points (3M, 2) in xy where the rays to surfaces below the object's top pass through the
    object's height range [bottom_z, top_z]: at its bottom (or the surface, if higher),
    halfway up and at its top."""
    if len(free_points) == 0:
        return np.empty((0, 2))
    P = np.asarray(free_points, dtype=float)
    C = np.asarray(camera_position, dtype=float)
    low = np.maximum(P[:, 2], bottom_z)
    samples = []
    for z in (low, (low + top_z) / 2, np.full(len(P), top_z)):
        t = (z - P[:, 2]) / (C[2] - P[:, 2])
        samples.append(P[:, :2] + (C[:2] - P[:, :2]) * t[:, None])
    return np.concatenate(samples)


def _spans(
    coords: np.ndarray, starts: np.ndarray, length: float, grow: float
) -> tuple[np.ndarray, np.ndarray]:
    """(first, end), (N,) ints each: the placements i in [first, end) whose interval
    [starts[i] - grow, starts[i] + length + grow] holds each coordinate. `starts` increase, so
    both bounds do (rounding is monotonic): those whose low bound is at most the coordinate
    are a prefix, those whose high bound is at least it a suffix."""
    end = np.searchsorted(starts - grow, coords, side="right")
    first = np.searchsorted(starts + length + grow, coords, side="left")
    return first, end


def _counts(
    along: tuple[np.ndarray, np.ndarray],
    across: tuple[np.ndarray, np.ndarray],
    shape: tuple[int, int],
) -> np.ndarray:
    """(na, nb) float32: how many points each placement (i, j) holds, from their spans along
    and across (_spans): a +1 -1 -1 +1 corner stamp per point summed up both axes, the count
    a (na, N) @ (N, nb) product of the hits would give in O(N + na nb)."""
    (i0, i1), (j0, j1) = along, across
    held = (i0 < i1) & (j0 < j1)
    width = shape[1] + 1
    first, end = i0[held] * width, i1[held] * width
    j0, j1 = j0[held], j1[held]
    size = (shape[0] + 1) * width
    plus = np.bincount(np.concatenate([first + j0, end + j1]), minlength=size)
    minus = np.bincount(np.concatenate([end + j0, first + j1]), minlength=size)
    stamps = (plus - minus).reshape(shape[0] + 1, width)
    return stamps.cumsum(axis=0).cumsum(axis=1)[: shape[0], : shape[1]].astype(np.float32)


@dataclass(frozen=True)
class _Placements:
    """The footprint's placements at one yaw: lower corners a (along) and b (across), the
    rotation from world xy to (along, across), and how many visible points each leaves out."""

    rotation: np.ndarray
    a: np.ndarray
    b: np.ndarray
    outside: np.ndarray  # (len(a), len(b)) float32


def _placements(
    yaw: float, inside_xy: np.ndarray, size: tuple[float, float], params: CompletionParams
) -> _Placements | None:
    """The placements at one yaw; None when the visible points span more than the model."""
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, s], [-s, c]])  # world xy -> (along, across)
    obj = inside_xy @ R.T
    # each column's extremes apart: a reduction of an (N, 2) array along its first axis costs
    # several times theirs
    along, across = obj[:, 0], obj[:, 1]
    length, width = size
    slack = 2 * params.inside_tolerance_m
    step = params.search_step_m
    a = np.arange(along.max() - length - slack, along.min() + slack + step / 2, step)
    b = np.arange(across.max() - width - slack, across.min() + slack + step / 2, step)
    if len(a) == 0 or len(b) == 0:
        return None
    g = params.inside_tolerance_m
    shape = (len(a), len(b))
    inside = _counts(_spans(along, a, length, g), _spans(across, b, width, g), shape)
    return _Placements(R, a, b, len(obj) - inside)


def _blocked(
    p: _Placements, free_xy: np.ndarray, size: tuple[float, float], params: CompletionParams
) -> np.ndarray:
    """(len(a), len(b)) float32: the free samples inside each placement (by the free
    tolerance)."""
    free = free_xy @ p.rotation.T
    length, width = size
    a, b, step = p.a, p.b, params.search_step_m
    # keep only the free samples near the placements (the rest cannot fall inside any)
    near = (
        (free[:, 0] > a[0] - step)
        & (free[:, 0] < a[-1] + length + step)
        & (free[:, 1] > b[0] - step)
        & (free[:, 1] < b[-1] + width + step)
    )
    free = free[near]
    f = -params.free_tolerance_m
    shape = (len(a), len(b))
    return _counts(_spans(free[:, 0], a, length, f), _spans(free[:, 1], b, width, f), shape)


Costs = tuple[np.ndarray, np.ndarray, np.ndarray]  # disagreements (len(a), len(b)), a, b


def _search(
    yaws: np.ndarray,
    inside_xy: np.ndarray,
    free_xy: np.ndarray,
    size: tuple[float, float],
    params: CompletionParams,
) -> list[Costs | None]:
    """The disagreement counts over the placements at each yaw (an infinite one where the
    visible points span more than the model), None at the yaws that cannot hold the fewest
    disagreements of them all: the visible points a placement leaves out are a lower bound of
    its count (free samples only add), so the yaws are counted in ascending bound, and those
    whose bound exceeds the fewest found are left."""
    placements = [_placements(float(y), inside_xy, size, params) for y in yaws]
    bounds = [math.inf if p is None else float(p.outside.min()) for p in placements]
    results: list[Costs | None] = [None] * len(yaws)
    best = math.inf
    for k in np.argsort(bounds, kind="stable").tolist():
        p = placements[k]
        if p is None:
            if math.isfinite(best):
                break  # every yaw left spans more than the model
            results[k] = (np.full((1, 1), np.inf), np.empty(0), np.empty(0))
            continue
        if bounds[k] > best:
            break
        cost = p.outside + _blocked(p, free_xy, size, params)
        results[k] = (cost, p.a, p.b)
        best = min(best, float(cost.min()))
    return results


def _within_reach(
    free_xy: np.ndarray, inside_xy: np.ndarray, size: tuple[float, float], params: CompletionParams
) -> np.ndarray:
    """The free samples that a placement at some yaw can hold, in their order: those nearer
    the visible points' centroid than hypot(length + m, width + m), m = 2 inside tolerances
    plus 1.5 search steps (and 1 mm for rounding). At any yaw _blocked keeps only samples
    within length + m along and width + m across of every visible point (its placements start
    no lower than the highest point less the length and slack, and end no higher than the
    lowest plus them), so within that distance of each point and of their centroid."""
    margin = 2 * params.inside_tolerance_m + 1.5 * params.search_step_m
    reach = math.hypot(size[0] + margin, size[1] + margin) + 0.001
    offsets = free_xy - inside_xy.mean(axis=0)
    return free_xy[(offsets**2).sum(axis=1) < reach**2]


def fit_model_footprint(
    inside_points: np.ndarray,
    free_points: np.ndarray,
    camera_position: np.ndarray,
    top_z: float,
    model: ObjectModel,
    yaw_guess: float,
    params: CompletionParams,
) -> Footprint | None:
    """The model's footprint that best agrees with the object's visible points and the
    surfaces seen around it (see the module doc); None without visible points, or when they
    span more than the model at every yaw.

    Of the placements with the fewest disagreements, the yaw is the median of their yaws and
    the position the mean of the best placements at that yaw (the hidden end is free to move
    under the occluder only as far as the visible points allow).
    """
    if len(inside_points) == 0:
        return None
    inside_xy = np.asarray(inside_points, dtype=float)[:, :2]
    bottom_z = top_z - 2 * model.half_extents[2]
    free_xy = free_space_samples(free_points, camera_position, top_z, bottom_z)
    size = model.footprint
    near = _within_reach(free_xy, inside_xy, size, params)

    def search(yaws: np.ndarray) -> list[Costs | None]:
        return _search(yaws, inside_xy, near, size, params)

    # every axis direction coarsely (the visible part's own axis may be far off), then finely
    # around the coarse yaws with the fewest disagreements (a yaw left by the search has more)
    coarse = yaw_guess + np.arange(-math.pi / 2, math.pi / 2, params.coarse_yaw_step_rad)
    coarse_best = [math.inf if r is None else float(r[0].min()) for r in search(coarse)]
    offsets = np.arange(
        -params.coarse_yaw_step_rad, params.coarse_yaw_step_rad + 1e-9, params.yaw_step_rad
    )
    low = min(coarse_best)
    if not math.isfinite(low):
        return None  # the visible points span more than the model at every yaw
    starts = [y for y, c in zip(coarse, coarse_best, strict=True) if c == low]
    yaws = np.unique(np.round(np.concatenate([y + offsets for y in starts]), 9))
    results = search(yaws)
    best = min(float(r[0].min()) for r in results if r is not None)
    if not math.isfinite(best):
        return None  # the visible points span more than the model at every yaw
    # the feasible placements' mean yaw (each yaw weighted by its number of best placements)
    weights = np.array([0.0 if r is None else float((r[0] == best).sum()) for r in results])
    i = int(np.argmin(np.abs(yaws - np.average(yaws, weights=weights))))
    if weights[i] == 0:
        i = int(np.argmax(weights))
    cost, a, b = results[i]  # (counted: it holds placements with the fewest disagreements)
    rows, cols = np.nonzero(cost == best)
    along = float(a[rows].mean()) + size[0] / 2
    across = float(b[cols].mean()) + size[1] / 2
    yaw = float(yaws[i])
    c, s = math.cos(yaw), math.sin(yaw)
    centre = np.array([c * along - s * across, s * along + c * across])
    evidence = len(inside_xy) + len(free_xy)
    return Footprint(centre, wrap_yaw(yaw), best / max(evidence, 1))


def wrap_yaw(yaw: float) -> float:
    """A box axis's yaw in (-pi/2, pi/2]."""
    yaw = (yaw + math.pi / 2) % math.pi - math.pi / 2
    return yaw + math.pi if yaw <= -math.pi / 2 else yaw


def complete_cloud(
    cloud: np.ndarray, footprint: Footprint, model: ObjectModel, top_z: float, spacing: float
) -> np.ndarray:
    """The cloud plus points on the model's top face (at top_z) where no visible point lies
    within 1.5 grid spacings: the part of the top the camera could not see."""
    length, width = model.footprint
    spacing = spacing if spacing > 0 else 0.003
    u = np.arange(-length / 2 + spacing / 2, length / 2, spacing)
    v = np.arange(-width / 2 + spacing / 2, width / 2, spacing)
    U, V = np.meshgrid(u, v, indexing="ij")
    c, s = math.cos(footprint.yaw), math.sin(footprint.yaw)
    xy = np.column_stack([c * U.ravel() - s * V.ravel(), s * U.ravel() + c * V.ravel()])
    xy += footprint.centre_xy
    if len(cloud):
        distance, _ = cKDTree(np.asarray(cloud)[:, :2]).query(xy)
        xy = xy[distance > 1.5 * spacing]
    added = np.column_stack([xy, np.full(len(xy), top_z)])
    return np.concatenate([np.asarray(cloud, dtype=float).reshape(-1, 3), added])
