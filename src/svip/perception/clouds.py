"""World-frame point clouds from a depth `Frame`: the scene cloud, one cloud per label, object
centres p_O (with half-extents and yaw) and gripper centres p_H.

Everything here is computed from the frame alone (depth, labels, K, camera pose): nothing reads
object poses from the simulator.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Collection
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import open3d as o3d
from scipy.ndimage import binary_dilation, find_objects, grey_dilation
from scipy.spatial import cKDTree

from svip.cell.objects import BoxShape, ObjectRegistry
from svip.perception.camera import Frame, validate_frame_arrays
from svip.perception.labels import Label, label_value
from svip.perception.models import (
    CompletionParams,
    ObjectModel,
    complete_cloud,
    fit_model_footprint,
    needs_model,
)
from svip.perception.occlusion import occluded_fraction


@dataclass(frozen=True)
class TiltParams:
    """How a resting object's lean is read from its cloud (the `clouds.tilt:` section of
    perception.yaml; see `lean_angle`)."""

    min_deg: float = 0.0  # a rise below this reads as lying flat; 0: leans are never read
    bin_m: float = 0.01  # along the object's axis
    top_percentile: float = 90.0  # of each bin's heights: its top face
    inlier_m: float = 0.004  # bins this far off the fitted line are dropped, the line refitted
    min_bins: int = 4
    min_elongation: float = 2.0  # long half extent over the next: the objects whose axis is read

    @classmethod
    def from_mapping(cls, m: dict[str, Any]) -> TiltParams:
        d = cls()
        return cls(**{k: type(getattr(d, k))(m.get(k, getattr(d, k))) for k in d.__dict__})


def lean_angle(cloud: np.ndarray, yaw: float, params: TiltParams) -> float:
    """The rise (rad) of an elongated object's top face along its principal axis (the
    direction `yaw` in the xy plane; positive: rising that way), 0 when below
    `params.min_deg` or not readable.

    Rule: the top of the cloud in bins along the axis (a percentile of each bin's heights: the
    face the camera sees, above the points that bled onto the support below it), a line fitted
    to those tops, bins off it dropped and the line refitted. Not the cloud's principal axis:
    the hidden-part completion and a mask bled onto the support add flat points, which pull a
    line through all the points toward level (docs/decisions.md, "A leaning object")."""
    if params.min_deg <= 0 or len(cloud) < 3 * params.min_bins:
        return 0.0
    axis = np.array([math.cos(yaw), math.sin(yaw)])
    along = (cloud[:, :2] - cloud[:, :2].mean(axis=0)) @ axis
    edges = np.arange(along.min(), along.max() + params.bin_m, params.bin_m)
    index = np.digitize(along, edges)
    tops = [
        (
            float(along[index == k].mean()),
            float(np.percentile(cloud[index == k, 2], params.top_percentile)),
        )
        for k in np.unique(index)
        if np.count_nonzero(index == k) >= 3
    ]
    if len(tops) < params.min_bins:
        return 0.0
    s, z = np.array(tops).T
    keep = np.ones(len(s), dtype=bool)
    for _ in range(3):
        slope, offset = np.polyfit(s[keep], z[keep], 1)
        keep = np.abs(slope * s + offset - z) < params.inlier_m
        if np.count_nonzero(keep) < params.min_bins:
            return 0.0
    slope, _ = np.polyfit(s[keep], z[keep], 1)
    angle = math.atan(float(slope))
    return angle if abs(angle) >= math.radians(params.min_deg) else 0.0


@dataclass(frozen=True)
class CloudParams:
    """How clouds are filtered and objects measured (the `clouds:` section of perception.yaml)."""

    voxel_size_m: float = 0.003
    # Coarser grids for big, plain surfaces (label -> voxel size), to keep filtering fast.
    voxel_size_by_label: tuple[tuple[int, float], ...] = (
        (Label.TABLE, 0.01),
        (Label.ROBOT, 0.006),
    )
    stat_nb_neighbors: int = 12
    stat_std_ratio: float = 2.5
    radius_nb_points: int = 3
    radius_m: float = 0.015
    # The labels whose clouds perceive only voxel-downsamples (no outlier filters): the cell
    # parts, whose points nothing reads but a view of the scene cloud (the table's height is
    # the median of its pixels' points; the planner's table and arms are the model's). A
    # measured object's or a gripper's cloud is always filtered.
    unfiltered_labels: tuple[int, ...] = (Label.TABLE, Label.ROBOT)
    min_points: int = 8
    # The objects measured (name, label): the graspable declared objects (config/objects.yaml).
    objects: tuple[tuple[str, int], ...] = ()
    grippers: tuple[tuple[str, Label], ...] = (
        ("left", Label.GRIPPER_LEFT),
        ("right", Label.GRIPPER_RIGHT),
    )
    # The labels of the scene cloud, in its order: the cell parts, then the declared objects.
    scene_labels: tuple[int, ...] = tuple(label for label in Label if label != Label.BACKGROUND)
    box_percentile: float = 2.0
    snap_bottom_to_table: bool = True
    support_snap_m: float = 0.06
    held_distance_m: float = 0.02
    occlusion_margin_m: float = 0.005
    # Object masks made consistent with the depth (see refine_masks; clearance 0: off).
    table_clearance_m: float = 0.008
    mask_growth_px: int = 4
    # A resting object's mask pixels higher than its model are kept where they rise from its
    # own pixels at most this much from one pixel to the next (an object leaning on something:
    # a ramp, not a gripper above it); 0: cut them all (see refine_masks).
    ramp_step_m: float = 0.0
    # A lifted object of known model keeps the points within its model plus this (trim_to_model).
    held_trim_m: float = 0.004
    # A resting object whose points spread past its footprint by more than this loses those
    # beyond it (plus held_trim_m) that lie this much lower than its own (trim_to_footprint);
    # 0: off.
    overflow_m: float = 0.01
    # The footprint's half-sizes (along, across; from the declared shape) of each measured
    # object whose shape is known, box or cylinder.
    footprints: tuple[tuple[str, tuple[float, float]], ...] = ()
    # Known object models (object name -> model: the box shapes of the measured objects) and
    # how partly hidden objects are fitted.
    models: tuple[tuple[str, ObjectModel], ...] = ()
    completion: CompletionParams = field(default_factory=CompletionParams)
    tilt: TiltParams = field(default_factory=TiltParams)

    def __post_init__(self) -> None:
        if self.voxel_size_m < 0 or any(v < 0 for _, v in self.voxel_size_by_label):
            raise ValueError("clouds.voxel_size_m must be >= 0 (0 turns voxel downsampling off)")
        if not 0 <= self.box_percentile < 50:
            raise ValueError("clouds.centre.box_percentile must be in [0, 50)")
        if self.min_points < 1:
            raise ValueError("clouds.min_points must be >= 1")

    @classmethod
    def from_mapping(cls, m: dict[str, Any], objects: ObjectRegistry) -> CloudParams:
        """From the `clouds:` section and the declared objects: the graspable ones are measured
        (or those an `objects:` list names), the scene cloud takes the cell parts and every
        object (or the `scene_labels:` listed), a box-shaped measured object is a model."""
        stat = m.get("statistical_outliers", {}) or {}
        radius = m.get("radius_outliers", {}) or {}
        centre = m.get("centre", {}) or {}
        grippers = m.get("grippers", {"left": "gripper_left", "right": "gripper_right"})
        voxel_by_label = m.get("voxel_size_by_label")
        default = cls()
        measured = m.get("objects", objects.graspable())
        return cls(
            voxel_size_m=float(m.get("voxel_size_m", default.voxel_size_m)),
            voxel_size_by_label=default.voxel_size_by_label
            if voxel_by_label is None
            else tuple((label_value(k, objects), float(v)) for k, v in voxel_by_label.items()),
            stat_nb_neighbors=int(stat.get("nb_neighbors", default.stat_nb_neighbors)),
            stat_std_ratio=float(stat.get("std_ratio", default.stat_std_ratio)),
            radius_nb_points=int(radius.get("nb_points", default.radius_nb_points)),
            radius_m=float(radius.get("radius_m", default.radius_m)),
            unfiltered_labels=tuple(label_value(str(k), objects) for k in m["unfiltered_labels"])
            if "unfiltered_labels" in m
            else default.unfiltered_labels,
            min_points=int(m.get("min_points", default.min_points)),
            objects=tuple((str(n), objects.label_of(str(n))) for n in measured),
            grippers=tuple((str(arm), Label.from_key(k)) for arm, k in grippers.items()),
            scene_labels=tuple(label_value(str(k), objects) for k in m["scene_labels"])
            if "scene_labels" in m
            else (*default.scene_labels, *objects.labels().values()),
            box_percentile=float(centre.get("box_percentile", default.box_percentile)),
            snap_bottom_to_table=bool(
                centre.get("snap_bottom_to_table", default.snap_bottom_to_table)
            ),
            support_snap_m=float(centre.get("support_snap_m", default.support_snap_m)),
            held_distance_m=float(centre.get("held_distance_m", default.held_distance_m)),
            occlusion_margin_m=float(m.get("occlusion_margin_m", default.occlusion_margin_m)),
            table_clearance_m=float(m.get("table_clearance_m", default.table_clearance_m)),
            mask_growth_px=int(m.get("mask_growth_px", default.mask_growth_px)),
            ramp_step_m=float(m.get("ramp_step_m", default.ramp_step_m)),
            held_trim_m=float(m.get("held_trim_m", default.held_trim_m)),
            overflow_m=float(m.get("overflow_m", default.overflow_m)),
            footprints=tuple(
                (n, tuple(float(h) for h in objects[n].shape.footprint_half)) for n in measured
            ),
            models=tuple(
                (n, ObjectModel(objects[n].shape.half_extents))
                for n in measured
                if isinstance(objects[n].shape, BoxShape)
            ),
            completion=CompletionParams.from_mapping(m.get("completion", {}) or {}),
            tilt=TiltParams.from_mapping(m.get("tilt", {}) or {}),
        )

    def label_of(self, key: str) -> int:
        """The label of a measured object; a KeyError lists the measured objects."""
        labels = dict(self.objects)
        if key not in labels:
            raise KeyError(f"{key!r} is not a measured object (measured: {', '.join(labels)})")
        return labels[key]

    @property
    def object_labels(self) -> tuple[int, ...]:
        """The labels of the measured objects, in their order."""
        return tuple(label for _, label in self.objects)

    def model_of(self, key: str) -> ObjectModel | None:
        """The known model of an object (None: not known)."""
        return dict(self.models).get(key)

    def footprint_of(self, key: str) -> tuple[float, float] | None:
        """The half-sizes (along, across) of an object's declared footprint (None: unknown)."""
        return dict(self.footprints).get(key)

    def voxel_size_of(self, label: int | None) -> float:
        """The voxel size for a label's cloud (its override, else the default)."""
        return dict(self.voxel_size_by_label).get(label, self.voxel_size_m)


@dataclass(frozen=True)
class ObjectBox:
    """What the camera tells of one object: a yaw-aligned box around its visible points."""

    centre: np.ndarray  # (3,) world, p_O
    half_extents: np.ndarray  # (3,) along the object's principal axis, its normal in xy, and z
    yaw: float  # of the principal axis in the xy plane, in (-pi/2, pi/2]


@dataclass(eq=False)
class Perception:
    """The perceived scene of one frame; hidden objects have empty clouds and None entries."""

    scene_cloud: np.ndarray  # (N, 3) world points of the scene labels
    labels: np.ndarray  # (N,) uint8 Label of each scene point
    object_clouds: dict[str, np.ndarray] = field(default_factory=dict)  # label key -> (M, 3)
    object_centres: dict[str, np.ndarray | None] = field(default_factory=dict)  # p_O
    object_yaw: dict[str, float | None] = field(default_factory=dict)
    object_half_extents: dict[str, np.ndarray | None] = field(default_factory=dict)
    # Fraction of the object's outline hidden by something nearer (0 = fully in view).
    object_occlusion: dict[str, float | None] = field(default_factory=dict)
    gripper_centres: dict[str, np.ndarray | None] = field(default_factory=dict)  # arm -> p_H
    gripper_clouds: dict[str, np.ndarray] = field(default_factory=dict)
    table_height: float | None = None
    stamp: float = 0.0
    # Objects this frame gives no good measurement of (svip.perception.evidence): filled in
    # from earlier frames (missed, or measured as it cannot be), or measured as it cannot be
    # with nothing to fill in. What is given of them is no evidence against a held account.
    unmeasured: frozenset[str] = frozenset()


_SQUARE = np.ones((3, 3), dtype=bool)  # a ring of one pixel in every direction
_ARM_LABELS = (int(Label.ROBOT), int(Label.GRIPPER_LEFT), int(Label.GRIPPER_RIGHT))


def camera_points(depth: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) in the optical frame for the valid (> 0) pixels, and the (H, W) valid mask.

    Points come in row-major pixel order, so `labels[mask]` gives each point's label.
    """
    depth = np.asarray(depth)
    mask = depth > 0
    du, dv = _pixel_offsets(depth.shape, K)
    z = depth[mask].astype(np.float64)  # only the valid pixels, cast (exactly) after the cut
    x = du[mask] * z / K[0, 0]
    y = dv[mask] * z / K[1, 1]
    return np.column_stack([x, y, z]), mask


@functools.lru_cache(maxsize=8)
def _offsets(height: int, width: int, cx: float, cy: float) -> tuple[np.ndarray, np.ndarray]:
    # whole images, not broadcast views: a mask cuts a contiguous image faster
    du = np.tile(np.arange(width, dtype=np.float64) - cx, (height, 1))
    dv = np.repeat((np.arange(height, dtype=np.float64) - cy)[:, None], width, axis=1)
    return du, dv


def _pixel_offsets(shape: tuple[int, ...], K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u - cx, v - cy) of every pixel (H, W), kept per image size and principal point: the
    rays of a camera are the same every frame."""
    return _offsets(int(shape[0]), int(shape[1]), float(K[0, 2]), float(K[1, 2]))


def backproject(
    depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) of the valid pixels of `depth` and the (H, W) valid mask."""
    depth = np.asarray(depth)
    validate_frame_arrays(
        depth, np.zeros(depth.shape, np.uint8) if depth.ndim == 2 else depth, K, T_world_cam
    )
    return _world_points(depth, K, T_world_cam)


def _world_points(
    depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    points, mask = camera_points(depth, np.asarray(K, dtype=float))
    T = np.asarray(T_world_cam, dtype=float)
    world = points @ T[:3, :3].T
    for i in range(3):  # a column at a time: the same sums, a third of a broadcast's cost
        world[:, i] += T[i, 3]
    return world, mask


EMPTY = np.empty((0, 3))


def filter_cloud(
    points: np.ndarray, params: CloudParams, label: int | None = None, outliers: bool = True
) -> np.ndarray:
    """Voxel downsample (the label's voxel size), then statistical and radius outlier removal
    (the points open3d's remove_statistical_outlier and remove_radius_outlier keep);
    `outliers` False: the voxel downsampling only."""
    if len(points) == 0:
        return EMPTY.copy()
    cloud = np.asarray(points, np.float64)
    voxel = params.voxel_size_of(label)
    if not outliers:
        return voxel_grid(cloud, voxel) if voxel > 0 else cloud
    if voxel > 0:
        o3d_cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud))
        cloud = np.asarray(o3d_cloud.voxel_down_sample(voxel).points).reshape(-1, 3)
    neighbours = None
    if params.stat_nb_neighbors > 0 and len(cloud) > params.stat_nb_neighbors:
        neighbours = cKDTree(cloud).query(cloud, k=params.stat_nb_neighbors)
        keep = statistical_inliers(neighbours[0], params.stat_std_ratio)
    else:
        keep = np.ones(len(cloud), bool)
    if params.radius_nb_points > 0 and keep.any():
        keep &= radius_inliers(cloud, keep, params.radius_nb_points, params.radius_m, neighbours)
    return cloud[keep]


def voxel_grid(points: np.ndarray, voxel: float, max_cells_per_point: int = 4) -> np.ndarray:
    """The points open3d's voxel_down_sample keeps, bit for bit (the mean of each voxel's
    points, summed in their order; the voxels from the points' minimum less half a voxel),
    in the order of the voxels' grid index instead of its hash map's; open3d's own where the
    grid spans more than max_cells_per_point cells a point (a sparse cloud, for which the
    counts' dense arrays cost more than its hash map).

    Used for the clouds nothing computes on (the cell parts'): open3d's grid took most of a
    640 x 480 frame's table cloud (110k points), numpy's columns and counts a half. The
    filtered clouds keep open3d's order, in which their means, axes and filters are summed."""
    if len(points) == 0:
        return EMPTY.copy()
    columns = [np.ascontiguousarray(points[:, i]) for i in range(3)]  # reductions along
    cells, sizes = [], []  # an (N, 3) array's first axis cost ten times a column's
    for column in columns:
        low = column.min() - voxel * 0.5
        cell = np.floor((column - low) / voxel).astype(np.intp)
        cells.append(cell)
        sizes.append(int(cell.max()) + 1)
    total = sizes[0] * sizes[1] * sizes[2]
    if total > max_cells_per_point * len(points):
        o3d_cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        return np.asarray(o3d_cloud.voxel_down_sample(voxel).points).reshape(-1, 3)
    key = (cells[0] * sizes[1] + cells[1]) * sizes[2] + cells[2]
    counts = np.bincount(key, minlength=total)
    occupied = np.flatnonzero(counts)
    out = np.empty((len(occupied), 3))
    n = counts[occupied].astype(np.float64)
    for i, column in enumerate(columns):
        out[:, i] = np.bincount(key, column, total)[occupied] / n
    return out


def statistical_inliers(distances: np.ndarray, std_ratio: float) -> np.ndarray:
    """Of points with the distances (N, k) to their k nearest (themselves among them): those
    whose mean distance is below the mean of those means plus std_ratio sample deviations; a
    point with no distance (all its neighbours on it) is out."""
    mean_distance = distances.reshape(len(distances), -1).mean(axis=1)
    valid = mean_distance > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = mean_distance[valid].mean() if valid.any() else np.nan
        spread = np.sqrt(((mean_distance[valid] - mean) ** 2).sum() / (valid.sum() - 1))
    return valid & (mean_distance < mean + std_ratio * spread)


def radius_inliers(
    points: np.ndarray,
    kept: np.ndarray,
    min_points: int,
    radius_m: float,
    neighbours: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Which of the `kept` points have more than `min_points` kept points (themselves among
    them) within radius_m (the others and those not kept: False).

    `neighbours` (distances, indices (N, k)) of each point's k nearest among all `points`
    decide most points at once: one with more such kept neighbours within the radius is in,
    and one whose list reaches beyond the radius has them all in it. Only the rest are
    searched for, among the kept points, as whether the (min_points + 1)-th nearest is
    within the radius (a search that stops there)."""
    out = np.zeros(len(points), bool)
    undecided = kept.copy()
    if neighbours is not None:
        distances, indices = (a.reshape(len(points), -1) for a in neighbours)
        within = (distances <= radius_m) & kept[indices]
        count = within.sum(axis=1)
        out = kept & (count > min_points)
        undecided = kept & ~out & ~(distances[:, -1] > radius_m)
    if undecided.any():
        k = min_points + 1
        bound = np.nextafter(radius_m, np.inf)  # within: at most radius_m, as a ball query
        tree = cKDTree(points[kept])
        nearest, _ = tree.query(points[undecided], k=k, distance_upper_bound=bound)
        out[undecided] = nearest.reshape(-1, k)[:, -1] <= radius_m
    return out


def principal_yaw(points: np.ndarray) -> float:
    """Angle of the main axis of the points' xy spread, wrapped to (-pi/2, pi/2]."""
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    eigvals, eigvecs = np.linalg.eigh(xy.T @ xy)
    axis = eigvecs[:, np.argmax(eigvals)]
    yaw = math.atan2(axis[1], axis[0])
    if yaw <= -math.pi / 2:
        yaw += math.pi
    elif yaw > math.pi / 2:
        yaw -= math.pi
    return yaw


def fit_object_box(
    points: np.ndarray, params: CloudParams, floor_z: float | None = None
) -> ObjectBox:
    """Yaw-aligned robust box of an object's points; its centre is p_O.

    The box spans the [p, 100 - p] percentiles of the points on each axis (p = box_percentile).
    If `floor_z` is given (the object rests on a support at that height), the box's bottom, which
    the camera cannot see from above, is taken down to it.
    """
    if len(points) == 0:
        raise ValueError("fit_object_box: no points")
    yaw = principal_yaw(points) if len(points) >= 2 else 0.0
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    local = points @ R  # coordinates along (axis, normal, z)
    p = params.box_percentile
    lo, hi = np.percentile(local, [p, 100 - p], axis=0)  # one partition: the same values
    if floor_z is not None and floor_z < lo[2]:
        lo[2] = floor_z
    return ObjectBox(centre=R @ ((lo + hi) / 2), half_extents=(hi - lo) / 2, yaw=yaw)


def is_held(points: np.ndarray, gripper_clouds: list[np.ndarray], distance_m: float) -> bool:
    """Whether any gripper point lies within distance_m of the object's points."""
    fingers = [g for g in gripper_clouds if len(g)]
    if not fingers or len(points) == 0:
        return False
    nearest, _ = cKDTree(points).query(np.concatenate(fingers), distance_upper_bound=distance_m)
    return bool(np.isfinite(nearest).any())


def resting_floor(
    points: np.ndarray,
    gripper_clouds: list[np.ndarray],
    table_height: float | None,
    params: CloudParams,
) -> float | None:
    """The table height if the object rests on the table, else None.

    An object rests on the table when its lowest visible point is within support_snap_m of the
    table plane, or when no gripper holds it (an object nothing holds stands on a support).
    """
    if not params.snap_bottom_to_table or table_height is None or len(points) == 0:
        return None
    lowest = float(np.percentile(points[:, 2], params.box_percentile))
    if lowest < table_height - params.support_snap_m:
        return None  # below the table plane: not standing on it
    if lowest - table_height < params.support_snap_m:
        return table_height
    held = is_held(points, gripper_clouds, params.held_distance_m)
    return None if held else table_height


def _ramp(seed: np.ndarray, candidates: np.ndarray, heights: np.ndarray, step: float) -> np.ndarray:
    """The candidate pixels reached from the seed pixels through neighbours (8-connected), each
    no more than `step` higher than the highest reached pixel beside it."""
    reached = seed & candidates
    pending = candidates & ~reached
    while pending.any():
        beside = grey_dilation(np.where(reached, heights, -np.inf), footprint=_SQUARE)
        new = pending & (heights - beside <= step)
        if not new.any():
            break
        reached |= new
        pending &= ~new
    return reached


def refine_masks(
    labels: np.ndarray,
    heights: np.ndarray,
    valid: np.ndarray,
    params: CloudParams,
    boxes: list[tuple[slice, slice] | None] | None = None,
) -> np.ndarray:
    """The label image with each object's mask made consistent with the depth, as a
    segmenter's masks err at their borders (eroded or dilated by a few pixels):
    - an object pixel no higher than table_clearance_m above the table plane is the table
      (a mask that bled past the object took table pixels, at the table's depth);
    - table or background pixels next to the mask that stand higher than that are the
      object's (a mask that fell short of its border), grown up to mask_growth_px pixels;
    - for an object of known model resting on the table, pixels higher than its model (by
      more than the clearance) are not its (an arm or gripper above it), and are not grown
      into, unless they rise from its own pixels by less than ramp_step_m from pixel to pixel,
      away from the arms (its raised end when it leans on something: a gripper above stands a
      step higher, and a finger's face seen aslant lies next to the gripper's pixels).
    `heights` (H, W) are the pixels' heights above the table plane, `valid` where the depth
    is, `boxes` find_objects(labels) where the caller has them. Gripper and arm pixels are
    left as labelled (their depth tells nothing). An object's refined mask lies within its
    `refined_window`."""
    out = labels.copy()
    clearance = params.table_clearance_m
    if boxes is None:
        boxes = find_objects(labels)  # each label's bounding box (None: no pixel), in one pass
    for key, obj in params.objects:
        window = refined_window(boxes, obj, params, labels.shape)
        if window is None:
            continue
        labels_w, heights_w, out_w = labels[window], heights[window], out[window]  # out_w: a
        above = valid[window] & (heights_w > clearance)  # view, written through
        free = above & ((labels_w == Label.TABLE) | (labels_w == Label.BACKGROUND))
        mask = labels_w == obj
        out_w[mask & valid[window] & ~above] = Label.TABLE
        inside = above
        model = params.model_of(key)
        if model is not None and (mask & above).any():
            top = 2 * model.half_extents[2] + clearance
            if np.percentile(heights_w[mask & above], 10) < top:
                # it rests on the table (most of it is no higher than its model): what the
                # mask holds higher up is an arm or gripper above it that it bled onto
                inside = above & (heights_w <= top)
                if params.ramp_step_m > 0 and (mask & above & ~inside).any():
                    # no higher than the model's diagonal, and not near an arm within that
                    # height: a finger's face seen aslant rises smoothly too (a gripper high up
                    # that hides part of the object is no such finger)
                    reach = 2 * float(np.linalg.norm(model.half_extents)) + clearance
                    near = np.isin(labels_w, _ARM_LABELS) & (heights_w <= reach)
                    if near.any():
                        near = binary_dilation(near, _SQUARE, params.mask_growth_px)
                    rising = mask & above & (heights_w <= reach) & ~near
                    inside |= _ramp(mask & inside, rising, heights_w, params.ramp_step_m)
                out_w[mask & above & ~inside] = Label.BACKGROUND
        grown = mask & inside
        for _ in range(params.mask_growth_px):
            ring = binary_dilation(grown, structure=_SQUARE) & free & inside & ~grown
            if not ring.any():
                break
            grown |= ring
        out_w[grown & ~mask] = obj
    return out


def refined_window(
    boxes: list[tuple[slice, slice] | None],
    label: int,
    params: CloudParams,
    shape: tuple[int, ...],
) -> tuple[slice, slice] | None:
    """The window refine_masks works an object's mask in (None: no pixel of the label): its
    bounding box among `boxes` (find_objects') and a frame of mask_growth_px + 1, all it
    may grow into."""
    if label > len(boxes) or boxes[label - 1] is None:
        return None
    return _framed(boxes[label - 1], params.mask_growth_px + 1, shape)


def _framed(box: tuple[slice, slice], margin: int, shape: tuple[int, ...]) -> tuple[slice, slice]:
    """A bounding box (find_objects') with `margin` pixels more each side, within the image."""
    rows, cols = box
    return (
        slice(max(rows.start - margin, 0), min(rows.stop + margin, shape[0])),
        slice(max(cols.start - margin, 0), min(cols.stop + margin, shape[1])),
    )


def label_clouds(
    points: np.ndarray,
    point_labels: np.ndarray,
    labels: set[int],
    params: CloudParams,
    unfiltered: Collection[int] = (),
) -> dict[int, np.ndarray]:
    """The filtered cloud of each label in `labels` (empty (0, 3) where it is not seen); those
    of the labels in `unfiltered` voxel-downsampled only."""
    # one stable sort groups the points by label in their order, as points[point_labels ==
    # lab] would give each group, without a pass over every point per label
    # (np.take of rows: a quarter of the cost of indexing with the same rows)
    order = np.argsort(point_labels, kind="stable")
    counts = np.bincount(point_labels, minlength=max(labels, default=0) + 1)
    ends = np.cumsum(counts)
    return {
        lab: filter_cloud(
            np.take(points, order[ends[lab] - counts[lab] : ends[lab]], axis=0),
            params,
            lab,
            lab not in unfiltered,
        )
        for lab in labels
    }


def trim_to_model(points: np.ndarray, model: ObjectModel, tolerance_m: float) -> np.ndarray:
    """The points of a lifted object of known model that can be of it: within its model's
    half-extents (plus tolerance_m) of the points' median along and across its principal
    axis, and no higher than its height above their median. A mask that bled onto the fingers
    holding the object takes finger points beside and above it (objects are carried level;
    their long axis is clear). Its own points, seen whole or in part, lie within that
    window."""
    if len(points) < 3:
        return points
    yaw = principal_yaw(points)
    c, s = math.cos(yaw), math.sin(yaw)
    local = points @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    mid = np.median(local, axis=0)
    half = np.asarray(model.half_extents, dtype=float)
    keep = np.all(np.abs(local[:, :2] - mid[:2]) <= half[:2] + tolerance_m, axis=1)
    keep &= local[:, 2] <= mid[2] + 2 * half[2] + tolerance_m
    return points[keep] if keep.sum() >= 3 else points


def trim_to_footprint(
    points: np.ndarray, footprint: tuple[float, float], tolerance_m: float, lower_m: float
) -> np.ndarray:
    """The points of a resting object less those its mask took from a lower neighbour: beyond
    its footprint (half-sizes along and across, plus tolerance_m) of the median of its points,
    along and across their principal axis, and lower than the median height of the points
    within it by more than lower_m. A mask that bled onto a neighbour (a pole's onto the
    socket beside it: a third of its points on the socket's top, 5 cm away and 20 cm below
    its own) spreads the points past the footprint; its own points are most of them, so the
    median lies near its own, and is taken again from the points within (twice), which the
    bled part no longer pulls aside. Points beyond it at the object's own height are kept: an
    object wider than declared is not cut down to its declaration, and a mask bled onto a
    taller neighbour lost those pixels already (refine_masks)."""
    if len(points) < 3:
        return points
    inside = np.ones(len(points), dtype=bool)
    for _ in range(3):
        kept = points[inside]
        if len(kept) < 3:
            return points
        yaw = principal_yaw(kept)
        c, s = math.cos(yaw), math.sin(yaw)
        local = (points[:, :2] - np.median(kept[:, :2], axis=0)) @ np.array([[c, -s], [s, c]])
        inside = np.all(np.abs(local) <= np.asarray(footprint) + tolerance_m, axis=1)
    if inside.sum() < 3:
        return points
    lower = points[:, 2] < np.median(points[inside, 2]) - lower_m
    return points[inside | ~lower]


def overflows(half_extents: np.ndarray, footprint: tuple[float, float], margin_m: float) -> bool:
    """Whether a box (half-extents along, across its principal axis) is larger than a
    footprint by more than margin_m on either axis."""
    return bool(np.any(np.asarray(half_extents[:2]) > np.asarray(footprint) + margin_m))


def measure_object(
    cloud: np.ndarray,
    gripper_clouds: list[np.ndarray],
    table_height: float | None,
    params: CloudParams,
) -> ObjectBox | None:
    """The object's box, or None when too few of its points are seen."""
    if len(cloud) < params.min_points:
        return None
    return fit_object_box(cloud, params, resting_floor(cloud, gripper_clouds, table_height, params))


@dataclass(frozen=True)
class FramePoints:
    """Every valid pixel of a frame as a world point, its label, and the camera's position."""

    points: np.ndarray  # (N, 3)
    labels: np.ndarray  # (N,) uint8
    camera_position: np.ndarray  # (3,)


def measure_hidden_object(
    key: str,
    cloud: np.ndarray,
    box: ObjectBox,
    pixels: FramePoints,
    resting: bool,
    params: CloudParams,
) -> tuple[ObjectBox, np.ndarray]:
    """The box and cloud of an object resting on the table whose visible box falls short of
    its known model (something nearer hides part of it): the model's footprint fitted to the
    frame and the cloud completed on the hidden part of its top face. Unchanged when the
    object has no model, is not short of it, is seen topped well below the model's top
    (`max_top_drop_m`: not its top face), or no placement of the model agrees with the
    frame."""
    model = params.model_of(key)
    settings = params.completion
    if model is None or not settings.enabled or not resting:
        return box, cloud
    if not needs_model(box.half_extents, model, settings):
        return box, cloud
    h = model.half_extents
    if h[0] >= params.tilt.min_elongation * h[1] and lean_angle(cloud, box.yaw, params.tilt):
        # A leaning object is not short of its model but foreshortened: completed flat at its
        # top's height it gained a plane of points that was never there (the tilted peg)
        return box, cloud
    top_z = float(np.percentile(cloud[:, 2], 100 - params.box_percentile))
    floor = float(box.centre[2] - box.half_extents[2])  # the table: it rests there
    if floor + 2 * h[2] - top_z > settings.max_top_drop_m:
        # Its visible top is well below the model's: what is seen is not the top face of the
        # object resting there, and a top face completed at that height is a whole object
        # made up. A socket lifted 10 cm had its mask bled onto the table behind it (a
        # fragment 1.5 cm high, 9 cm beside it); completed, it was a full socket lying on the
        # table, and the held account and the transfer's check took the socket for dropped.
        return box, cloud
    reach = model.footprint[0] + 0.02  # the visible part may be at one end of the object
    # the points within reach of the centre in xy, among those within reach of it in x (and
    # a margin for the distance's rounding): the same points, in their order
    x = pixels.points[:, 0]
    band = np.flatnonzero(np.abs(x - box.centre[0]) < reach * (1 + 1e-9))
    points = pixels.points[band]
    near = np.linalg.norm(points[:, :2] - box.centre[:2], axis=1) < reach
    free = near & (points[:, 2] < top_z - settings.free_margin_m)
    free &= pixels.labels[band] != params.label_of(key)
    footprint = fit_model_footprint(
        cloud, points[free], pixels.camera_position, top_z, model, box.yaw, settings
    )
    if footprint is None or footprint.disagreement > settings.max_disagreement:
        return box, cloud
    half = np.array([*model.half_extents[:2], box.half_extents[2]])
    centre = np.array([*footprint.centre_xy, box.centre[2]])
    completed = complete_cloud(cloud, footprint, model, top_z, params.voxel_size_m)
    return ObjectBox(centre=centre, half_extents=half, yaw=footprint.yaw), completed


def perceive(frame: Frame, config: Any) -> Perception:
    """Clouds, object boxes and gripper centres of one frame.

    `config` is a PerceptionConfig (its `cloud` part is used) or a CloudParams.
    """
    params: CloudParams = getattr(config, "cloud", config)
    if not isinstance(params, CloudParams):
        raise ValueError(
            f"perceive: expected a PerceptionConfig or CloudParams, got {type(config).__name__}"
        )
    points, mask = _world_points(frame.depth, frame.K, frame.T_world_cam)  # a Frame's arrays
    if len(points) == 0:  # were validated when it was made
        raise ValueError("depth: no valid pixel in the frame (all missing)")
    pixel_labels = np.asarray(frame.labels)
    table_z = points[:, 2][pixel_labels[mask] == Label.TABLE]
    table_height = float(np.median(table_z)) if len(table_z) else None
    # each label's bounding box, in one pass: where an object's mask is refined and found
    boxes = find_objects(pixel_labels)
    refined = table_height is not None and params.table_clearance_m > 0
    if refined:
        heights = np.zeros(mask.shape)
        heights[mask] = points[:, 2] - table_height
        pixel_labels = refine_masks(pixel_labels, heights, mask, params, boxes)
    wanted = (
        set(params.scene_labels)
        | set(params.object_labels)
        | {int(lab) for _, lab in params.grippers}
    )
    measured = {*params.object_labels, *(int(lab) for _, lab in params.grippers)}
    unfiltered = set(params.unfiltered_labels) - measured
    point_labels = pixel_labels[mask]
    clouds = label_clouds(points, point_labels, wanted, params, unfiltered)

    perception = Perception(
        scene_cloud=np.concatenate([clouds[lab] for lab in params.scene_labels] or [EMPTY]),
        labels=np.concatenate(
            [np.full(len(clouds[lab]), lab, np.uint8) for lab in params.scene_labels]
            or [np.empty(0, np.uint8)]
        ),
        table_height=table_height,
        stamp=frame.stamp,
    )
    for arm, lab in params.grippers:
        cloud = clouds[lab]
        perception.gripper_clouds[arm] = cloud
        perception.gripper_centres[arm] = (
            cloud.mean(axis=0) if len(cloud) >= params.min_points else None
        )
    gripper_clouds = list(perception.gripper_clouds.values())
    pixels = FramePoints(points, point_labels, np.asarray(frame.T_world_cam)[:3, 3])
    arms = np.isin(pixel_labels, [Label.ROBOT, *(lab for _, lab in params.grippers)])
    for key, lab in params.objects:
        cloud = clouds[lab]
        model = params.model_of(key)
        if model is not None and resting_floor(cloud, gripper_clouds, table_height, params) is None:
            cloud = trim_to_model(cloud, model, params.held_trim_m)  # lifted: in the fingers
        box = measure_object(cloud, gripper_clouds, table_height, params)
        footprint = params.footprint_of(key)
        if (
            box is not None
            and footprint is not None
            and params.overflow_m > 0
            and overflows(box.half_extents, footprint, params.overflow_m)
            and resting_floor(cloud, gripper_clouds, table_height, params) is not None
        ):  # resting, spread past its footprint: its mask bled onto a neighbour
            cloud = trim_to_footprint(cloud, footprint, params.held_trim_m, params.overflow_m)
            box = measure_object(cloud, gripper_clouds, table_height, params)
        occlusion = None
        if box is not None:  # its pixels are within its (refined) mask's window
            window = (
                refined_window(boxes, lab, params, pixel_labels.shape)
                if refined
                else (boxes[lab - 1] if lab <= len(boxes) else None)
            )
            if window is not None:
                object_mask = pixel_labels[window] == lab
                margin = params.occlusion_margin_m
                occlusion = occluded_fraction(frame.depth, object_mask, margin, arms, window)
        if box is not None and occlusion:
            resting = resting_floor(cloud, gripper_clouds, table_height, params) is not None
            box, cloud = measure_hidden_object(key, cloud, box, pixels, resting, params)
        perception.object_clouds[key] = cloud
        perception.object_centres[key] = None if box is None else box.centre
        perception.object_yaw[key] = None if box is None else box.yaw
        perception.object_half_extents[key] = None if box is None else box.half_extents
        perception.object_occlusion[key] = occlusion
    return perception
