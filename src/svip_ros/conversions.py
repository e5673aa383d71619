"""Conversions between ROS messages and the core's numpy arrays and dataclasses.

Every function validates what it reads and raises ValueError naming what is wrong, so a node can
answer a bad message with an error instead of crashing.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence

import mujoco
import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from sensor_msgs.msg import CameraInfo, Image, JointState, PointCloud2, PointField
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg
from trajectory_msgs.msg import JointTrajectoryPoint

from svip.action_layout import ARM_DOF, ARM_JOINT_INDICES, ARMS
from svip.bags.episode import ObjectSample
from svip.bags.ros_time import ns_to_sec_nanosec, sec_nanosec_to_ns
from svip.control import JointTrajectory
from svip.scene_graph.graph import Edge, GraphNode
from svip.scene_graph.graph import SceneGraph as CoreSceneGraph
from svip.scene_graph.poses import check_pose
from svip_msgs.msg import (
    DetectedObject,
    DetectedObjects,
    ObjectTrajectory,
    Obstacle,
    SceneGraphEdge,
    SceneGraphNode,
    SwitchingCondition,
)
from svip_msgs.msg import Plan as PlanMsg
from svip_msgs.msg import PlanStep as PlanStepMsg
from svip_msgs.msg import SceneGraph as SceneGraphMsg

# -- time -----------------------------------------------------------------------------------


def to_stamp(seconds: float) -> Time:
    if not math.isfinite(seconds) or seconds < 0:
        raise ValueError(f"time must be finite and >= 0, got {seconds}")
    # whole nanoseconds first: 1.9999999999 s is (2, 0), not (1, 0) as rounding the fraction
    # alone would give
    sec, nanosec = divmod(round(seconds * 1e9), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def from_stamp(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def header(seconds: float, frame_id: str = "world") -> Header:
    return Header(stamp=to_stamp(seconds), frame_id=frame_id)


def check_frame(hdr: Header, expected: str, what: str) -> None:
    """ValueError unless the message is in frame `expected` (positions in another frame would
    be read as if they were in this one)."""
    if hdr.frame_id != expected:
        raise ValueError(f"{what}: in frame '{hdr.frame_id}', expected '{expected}'")


# -- arrays ---------------------------------------------------------------------------------


def finite_vector(values: Sequence[float], length: int | None, what: str) -> np.ndarray:
    """values as a float64 vector; ValueError if the length is wrong or any value is not finite."""
    array = np.asarray(values, dtype=np.float64).reshape(-1)
    if length is not None and array.size != length:
        raise ValueError(f"{what}: expected {length} values, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what}: contains NaN or infinite values")
    return array


def point(xyz: Sequence[float]) -> Point:
    x, y, z = finite_vector(xyz, 3, "point")
    return Point(x=float(x), y=float(y), z=float(z))


def from_point(p: Point, what: str = "point") -> np.ndarray:
    return finite_vector([p.x, p.y, p.z], 3, what)


def pose(position: Sequence[float], quaternion_wxyz: Sequence[float] = (1.0, 0, 0, 0)) -> Pose:
    w, x, y, z = finite_vector(quaternion_wxyz, 4, "quaternion")
    return Pose(position=point(position), orientation=Quaternion(w=w, x=x, y=y, z=z))


def from_pose(p: Pose, what: str = "pose") -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), quaternion wxyz (4,), normalized); ValueError on NaN or a zero quaternion."""
    q = finite_vector([p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z], 4, what)
    norm = np.linalg.norm(q)
    if norm < 1e-9:
        raise ValueError(f"{what}: zero quaternion")
    return from_point(p.position, what), q / norm


def joint_state(seconds: float, names: Sequence[str], positions: Sequence[float]) -> JointState:
    positions = finite_vector(positions, len(names), "joint positions")
    return JointState(header=header(seconds), name=list(names), position=positions.tolist())


def from_joint_state(msg: JointState, names: Sequence[str]) -> np.ndarray:
    """Positions ordered as `names` (the message may list more joints, in any order)."""
    if len(msg.name) != len(msg.position):
        raise ValueError(f"JointState: {len(msg.name)} names but {len(msg.position)} positions")
    index = {n: i for i, n in enumerate(msg.name)}
    missing = [n for n in names if n not in index]
    if missing:
        raise ValueError(f"JointState: missing joints {missing}")
    return finite_vector([msg.position[index[n]] for n in names], len(names), "JointState")


# -- point clouds ---------------------------------------------------------------------------

_CLOUD_FIELDS = [
    PointField(name="x", offset=0, datatype=PointField.FLOAT32, count=1),
    PointField(name="y", offset=4, datatype=PointField.FLOAT32, count=1),
    PointField(name="z", offset=8, datatype=PointField.FLOAT32, count=1),
    PointField(name="label", offset=12, datatype=PointField.UINT32, count=1),
]
_CLOUD_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "<u4")])


def cloud(points: np.ndarray, labels: np.ndarray | None, hdr: Header) -> PointCloud2:
    """An unorganized PointCloud2 with fields x, y, z (float32) and label (uint32)."""
    points = np.asarray(points, dtype=np.float32)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"cloud: points must have shape (N, 3), got {points.shape}")
    labels = np.zeros(len(points), np.uint32) if labels is None else np.asarray(labels)
    if labels.shape != (len(points),):
        raise ValueError(f"cloud: labels must have shape ({len(points)},), got {labels.shape}")
    data = np.empty(len(points), _CLOUD_DTYPE)
    data["x"], data["y"], data["z"] = points.T
    data["label"] = labels.astype(np.uint32)
    return PointCloud2(
        header=hdr,
        height=1,
        width=len(points),
        fields=[copy.copy(f) for f in _CLOUD_FIELDS],  # the message's own: it may be edited
        is_bigendian=False,
        point_step=_CLOUD_DTYPE.itemsize,
        row_step=_CLOUD_DTYPE.itemsize * len(points),
        data=data.tobytes(),
        is_dense=True,
    )


def from_cloud(msg: PointCloud2, what: str = "cloud") -> tuple[np.ndarray, np.ndarray | None]:
    """(points (N,3) float64, labels (N,) or None); NaN points are dropped.

    Reads any cloud with float32 x, y, z fields (label is optional), organized or not.
    """
    fields = {f.name: f for f in msg.fields}
    for axis in "xyz":
        f = fields.get(axis)
        if f is None or f.datatype != PointField.FLOAT32:
            raise ValueError(f"{what}: needs float32 field '{axis}'")
    n = msg.width * msg.height
    if msg.point_step <= 0 or len(msg.data) != n * msg.point_step:
        raise ValueError(
            f"{what}: data has {len(msg.data)} bytes, expected {n} points x {msg.point_step}"
        )
    if msg.is_bigendian:
        raise ValueError(f"{what}: big-endian clouds are not supported")
    raw = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(n, msg.point_step)

    def column(name: str, dtype: str) -> np.ndarray:
        offset = fields[name].offset
        size = np.dtype(dtype).itemsize
        if offset + size > msg.point_step:
            raise ValueError(f"{what}: field '{name}' lies outside the point")
        return raw[:, offset : offset + size].copy().view(dtype).reshape(n)

    points = np.stack([column(a, "<f4") for a in "xyz"], axis=1).astype(np.float64)
    labels = None
    if "label" in fields:
        dtype = {PointField.UINT32: "<u4", PointField.UINT8: "u1", PointField.UINT16: "<u2"}.get(
            fields["label"].datatype
        )
        if dtype is None:
            raise ValueError(f"{what}: field 'label' must be an unsigned integer")
        labels = column("label", dtype).astype(np.int64)
    keep = np.all(np.isfinite(points), axis=1)
    return points[keep], (labels[keep] if labels is not None else None)


# -- images ---------------------------------------------------------------------------------

_ENCODINGS = {"32FC1": np.float32, "16UC1": np.uint16, "mono16": np.uint16, "mono8": np.uint8}


def image(array: np.ndarray, encoding: str, hdr: Header) -> Image:
    dtype = _ENCODINGS.get(encoding)
    if dtype is None:
        raise ValueError(f"image: unsupported encoding {encoding!r}")
    array = np.ascontiguousarray(array, dtype=dtype)
    if array.ndim != 2:
        raise ValueError(f"image: expected a 2-D array, got shape {array.shape}")
    h, w = array.shape
    return Image(
        header=hdr,
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=0,
        step=w * array.itemsize,
        data=array.tobytes(),
    )


def from_image(msg: Image, what: str = "image") -> np.ndarray:
    dtype = _ENCODINGS.get(msg.encoding)
    if dtype is None:
        raise ValueError(f"{what}: unsupported encoding {msg.encoding!r}")
    itemsize = np.dtype(dtype).itemsize
    if msg.height == 0 or msg.width == 0:
        raise ValueError(f"{what}: empty image")
    if msg.step != msg.width * itemsize or len(msg.data) != msg.height * msg.step:
        raise ValueError(
            f"{what}: {len(msg.data)} bytes do not fit {msg.height}x{msg.width} {msg.encoding}"
        )
    return np.frombuffer(bytes(msg.data), dtype=dtype).reshape(msg.height, msg.width).copy()


# -- the arms -------------------------------------------------------------------------------

ARM_JOINT_NAMES = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")


def arm_joint_names(arm: str) -> list[str]:
    """ROS joint names of one arm's block of the action layout: its joints, then the gripper."""
    return [f"{arm}_{j}" for j in ARM_JOINT_NAMES] + [f"{arm}_gripper"]


JOINT_NAMES = [name for arm in ARMS for name in arm_joint_names(arm)]  # the 14-number layout


def cell_joint_state(seconds: float, positions, velocities=None) -> JointState:
    msg = joint_state(seconds, JOINT_NAMES, positions)
    if velocities is not None:
        msg.velocity = finite_vector(velocities, len(JOINT_NAMES), "joint velocities").tolist()
    return msg


def from_joint_trajectory(msg: JointTrajectoryMsg, arm: str) -> JointTrajectory:
    """A trajectory_msgs/JointTrajectory for one arm -> svip.control.JointTrajectory.

    Joint names must be the arm's six joints (`left_waist`, ...), optionally with its gripper
    (`left_gripper`, 0..1), in any order; times come from time_from_start.
    """
    expected = arm_joint_names(arm)
    names = list(msg.joint_names)
    if sorted(names) not in (sorted(expected), sorted(expected[:ARM_DOF])):
        raise ValueError(
            f"trajectory for {arm}: joint_names must be {expected[:ARM_DOF]} (+ gripper)"
        )
    if not msg.points:
        raise ValueError(f"trajectory for {arm}: no points")
    order = [names.index(n) for n in expected[: len(names)]]
    positions = []
    for k, p in enumerate(msg.points):
        if len(p.positions) != len(names):
            raise ValueError(
                f"trajectory for {arm}: point {k} has {len(p.positions)} positions, "
                f"expected {len(names)}"
            )
        positions.append([p.positions[i] for i in order])
    times = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points]
    return JointTrajectory(times, positions)


def joint_trajectory(
    arm: str, trajectory: JointTrajectory, hdr: Header | None = None
) -> JointTrajectoryMsg:
    """svip.control.JointTrajectory for one arm -> trajectory_msgs/JointTrajectory."""
    names = arm_joint_names(arm)[: trajectory.dof]
    msg = JointTrajectoryMsg(header=hdr or Header(), joint_names=names)
    for t, q in zip(trajectory.times, trajectory.positions, strict=True):
        sec = int(t)
        msg.points.append(
            JointTrajectoryPoint(
                positions=[float(v) for v in q],
                time_from_start=Duration(sec=sec, nanosec=round((t - sec) * 1e9) % 1_000_000_000),
            )
        )
    return msg


# -- cameras --------------------------------------------------------------------------------


def camera_info(K: np.ndarray, width: int, height: int, hdr: Header) -> CameraInfo:
    K = np.asarray(K, dtype=np.float64)
    P = np.zeros((3, 4))
    P[:, :3] = K
    return CameraInfo(
        header=hdr,
        width=int(width),
        height=int(height),
        distortion_model="plumb_bob",
        d=[0.0] * 5,
        k=K.reshape(-1).tolist(),
        r=np.eye(3).reshape(-1).tolist(),
        p=P.reshape(-1).tolist(),
    )


def from_camera_info(msg: CameraInfo) -> np.ndarray:
    K = np.asarray(msg.k, dtype=np.float64).reshape(3, 3)
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError("CameraInfo: K must be finite with positive focal lengths")
    return K


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion (w, x, y, z)."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, dtype=np.float64).reshape(-1))
    return q


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, dtype=np.float64))
    return R.reshape(3, 3)


def pose_from_matrix(T: np.ndarray) -> Pose:
    T = np.asarray(T, dtype=np.float64)
    return pose(T[:3, 3], matrix_to_quaternion(T[:3, :3]))


def matrix_from_pose(p: Pose, what: str = "pose") -> np.ndarray:
    position, q = from_pose(p, what)
    T = np.eye(4)
    T[:3, :3] = quaternion_to_matrix(q)
    T[:3, 3] = position
    return T


# -- perception outputs and scene graphs (the scene graph monitor, bag replay) ---------------


def stamp_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds (exact)."""
    return sec_nanosec_to_ns(stamp.sec, stamp.nanosec)


def stamp_from_ns(ns: int) -> Time:
    if ns < 0:
        raise ValueError(f"time must be >= 0, got {ns} ns")
    sec, nanosec = ns_to_sec_nanosec(int(ns))
    return Time(sec=sec, nanosec=nanosec)


def _nan_point() -> Point:
    return Point(x=math.nan, y=math.nan, z=math.nan)


def detected_objects(hdr: Header, objects: dict[str, ObjectSample]) -> DetectedObjects:
    """Objects as perception reports them; an unknown box or yaw is sent as NaN."""
    msg = DetectedObjects(header=hdr)
    for name, sample in objects.items():
        half = sample.half_extents
        half = [math.nan] * 3 if half is None else finite_or_nan(half, 3, f"{name} half extents")
        msg.objects.append(
            DetectedObject(
                header=hdr,
                name=name,
                position=point(sample.position),
                half_extents=Vector3(x=half[0], y=half[1], z=half[2]),
                yaw=math.nan if sample.yaw is None else float(sample.yaw),
                num_points=int(sample.num_points),
            )
        )
    return msg


def finite_or_nan(values: Sequence[float], length: int, what: str) -> list[float]:
    """Floats of the given length, each finite or NaN (inf is an error)."""
    array = np.asarray(values, dtype=np.float64).reshape(-1)
    if array.size != length:
        raise ValueError(f"{what}: expected {length} values, got {array.size}")
    if np.any(np.isinf(array)):
        raise ValueError(f"{what}: infinite values")
    return array.tolist()


def from_detected_objects(msg: DetectedObjects) -> dict[str, ObjectSample]:
    """name -> ObjectSample; an object whose centre is all NaN is left out (not seen).

    ValueError for an empty or repeated name, a partly NaN centre, negative half extents.
    """
    out: dict[str, ObjectSample] = {}
    for obj in msg.objects:
        if not obj.name:
            raise ValueError("DetectedObjects: an object without a name")
        if obj.name in out:
            raise ValueError(f"DetectedObjects: object '{obj.name}' listed twice")
        centre = np.array([obj.position.x, obj.position.y, obj.position.z], dtype=np.float64)
        if np.all(np.isnan(centre)):
            continue
        centre = finite_vector(centre, 3, f"object '{obj.name}' position")
        half = np.array(
            finite_or_nan(
                [obj.half_extents.x, obj.half_extents.y, obj.half_extents.z],
                3,
                f"object '{obj.name}' half extents",
            )
        )
        if np.any(half < 0):
            raise ValueError(f"object '{obj.name}': negative half extents {half}")
        yaw = float(obj.yaw)
        if math.isinf(yaw):
            raise ValueError(f"object '{obj.name}': infinite yaw")
        out[obj.name] = ObjectSample(
            position=centre,
            half_extents=None if np.any(np.isnan(half)) else half,
            yaw=None if math.isnan(yaw) else yaw,
            num_points=int(obj.num_points),
        )
    return out


_NODE_KINDS = {
    "gripper": SceneGraphNode.GRIPPER,
    "region": SceneGraphNode.REGION,
    "object": SceneGraphNode.OBJECT,
}
_KIND_NAMES = {code: kind for kind, code in _NODE_KINDS.items()}
_NO_POSE = (math.nan,) * 7


def _edge_pose(values: np.ndarray | None) -> Pose:
    x, y, z, qw, qx, qy, qz = _NO_POSE if values is None else (float(v) for v in values)
    return Pose(position=Point(x=x, y=y, z=z), orientation=Quaternion(w=qw, x=qx, y=qy, z=qz))


def scene_graph(graph: CoreSceneGraph, sequence: int, frame_id: str = "world") -> SceneGraphMsg:
    """A core SceneGraph -> svip_msgs/SceneGraph. Unknown node positions and edges without a
    pose are sent as NaN; header.stamp is the graph's stamp."""
    msg = SceneGraphMsg(header=header(max(graph.stamp, 0.0), frame_id), sequence=int(sequence))
    for node in graph.nodes:
        position = _nan_point() if node.position is None else point(node.position)
        msg.nodes.append(
            SceneGraphNode(name=node.name, kind=_NODE_KINDS[node.kind], position=position)
        )
    for edge in graph.edges:
        configuration = [] if edge.configuration is None else edge.configuration.tolist()
        msg.edges.append(
            SceneGraphEdge(
                parent=edge.parent,
                child=edge.child,
                predicate=edge.predicate,
                pose=_edge_pose(edge.pose),
                configuration=configuration,
            )
        )
    return msg


def from_scene_graph(msg: SceneGraphMsg) -> tuple[CoreSceneGraph, int]:
    """svip_msgs/SceneGraph -> (core SceneGraph, sequence); ValueError naming what is wrong."""
    nodes = []
    for n in msg.nodes:
        kind = _KIND_NAMES.get(n.kind)
        if kind is None:
            raise ValueError(f"SceneGraph: node '{n.name}' has unknown kind {n.kind}")
        position = np.array([n.position.x, n.position.y, n.position.z], dtype=np.float64)
        nodes.append(GraphNode(n.name, kind, None if np.all(np.isnan(position)) else position))
    edges = []
    for e in msg.edges:
        p, o = e.pose.position, e.pose.orientation
        values = np.array([p.x, p.y, p.z, o.w, o.x, o.y, o.z], dtype=np.float64)
        pose = None
        if not np.all(np.isnan(values)):
            pose = check_pose(values, f"SceneGraph edge {e.predicate}({e.parent}, {e.child})")
        configuration = (
            np.asarray(e.configuration, dtype=np.float64) if len(e.configuration) else None
        )
        edges.append(Edge(e.parent, e.child, e.predicate, pose=pose, configuration=configuration))
    return CoreSceneGraph(tuple(nodes), tuple(edges), stamp=from_stamp(msg.header.stamp)), int(
        msg.sequence
    )


# -- switching conditions, object trajectories, obstacles (svip_policy services) -------------


def object_clouds(
    names: Sequence[str],
    clouds: Sequence[PointCloud2],
    min_points: int = 1,
    frame: str = "world",
    to_world: Callable[[Header, np.ndarray, str], np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """GetSwitchingCondition's object_names / object_clouds -> name -> points (N, 3), in the
    world when `to_world` (svip_ros.frames.KnownFrames.to_world) brings each cloud there.

    ValueError for a count mismatch, an empty or repeated name, a cloud in another frame than
    `frame` (with to_world: in a frame it does not know), a cloud with fewer than min_points
    points, or any NaN / infinite point (rejected, not dropped: a request must say exactly
    what the object is)."""
    names, clouds = list(names), list(clouds)
    if len(names) != len(clouds):
        raise ValueError(f"{len(names)} object names but {len(clouds)} object clouds")
    if not names:
        raise ValueError("no objects: give at least one object name and its cloud")
    out: dict[str, np.ndarray] = {}
    for name, msg in zip(names, clouds, strict=True):
        if not name:
            raise ValueError("an object without a name")
        if name in out:
            raise ValueError(f"object '{name}' listed twice")
        if to_world is None:
            check_frame(msg.header, frame, f"cloud of '{name}'")
        points, _ = from_cloud(msg, f"cloud of '{name}'")
        given = msg.width * msg.height
        if len(points) != given:
            raise ValueError(f"cloud of '{name}': {given - len(points)} NaN or infinite points")
        if len(points) < min_points:
            raise ValueError(
                f"cloud of '{name}': {len(points)} points, at least {min_points} needed"
            )
        out[name] = (
            points if to_world is None else to_world(msg.header, points, f"cloud of '{name}'")
        )
    return out


def object_trajectory(
    obj: str, gripper: str, positions: np.ndarray, rotations: np.ndarray
) -> ObjectTrajectory:
    """Poses positions (H, 3) and rotation matrices (H, 3, 3) -> svip_msgs/ObjectTrajectory."""
    positions = np.asarray(positions, dtype=np.float64)
    rotations = np.asarray(rotations, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 3 or rotations.shape != (len(positions), 3, 3):
        raise ValueError(
            f"trajectory of '{obj}': positions (H, 3) and rotations (H, 3, 3), got "
            f"{positions.shape} and {rotations.shape}"
        )
    poses = [pose(p, matrix_to_quaternion(R)) for p, R in zip(positions, rotations, strict=True)]
    return ObjectTrajectory(object=obj, gripper=gripper, poses=poses)


def from_object_trajectory(msg: ObjectTrajectory) -> tuple[str, str, np.ndarray, np.ndarray]:
    """-> (object, gripper, positions (H, 3), rotations (H, 3, 3))."""
    if not msg.poses:
        raise ValueError(f"trajectory of '{msg.object}': no poses")
    what = f"trajectory of '{msg.object}'"
    matrices = np.stack([matrix_from_pose(p, what) for p in msg.poses])
    return msg.object, msg.gripper, matrices[:, :3, 3], matrices[:, :3, :3]


def switching_condition(
    q_pre: Sequence[float] | None,
    q_eff: Sequence[float] | None,
    trajectories: Sequence[tuple[str, str, np.ndarray, np.ndarray]] = (),
) -> SwitchingCondition:
    """q_pre, q_eff (12 each: left 6, right 6; None for a sample without q, a SAMPLE_TAU
    reply's) and (object, gripper, positions, rotations) per object ->
    svip_msgs/SwitchingCondition."""
    if (q_pre is None) != (q_eff is None):
        raise ValueError("a switching condition has both q_pre and q_eff or neither")
    return SwitchingCondition(
        q_pre=[] if q_pre is None else finite_vector(q_pre, 12, "q_pre").tolist(),
        q_eff=[] if q_eff is None else finite_vector(q_eff, 12, "q_eff").tolist(),
        trajectories=[object_trajectory(*t) for t in trajectories],
    )


def from_switching_condition(
    msg: SwitchingCondition,
) -> tuple[np.ndarray | None, np.ndarray | None, list[tuple[str, str, np.ndarray, np.ndarray]]]:
    """-> (q_pre (12,), q_eff (12,), [(object, gripper, positions, rotations)]); q_pre and
    q_eff None when both are empty (a SAMPLE_TAU reply's samples)."""
    trajectories = [from_object_trajectory(t) for t in msg.trajectories]
    if len(msg.q_pre) == 0 and len(msg.q_eff) == 0:
        return None, None, trajectories
    return (
        finite_vector(msg.q_pre, 12, "q_pre"),
        finite_vector(msg.q_eff, 12, "q_eff"),
        trajectories,
    )


OBSTACLE_FEATURE_DIM = 5  # [is_box, is_cylinder, 3 sizes] (svip.collision.Shape.feature)


def obstacle(name: str, position: Sequence[float], feature: Sequence[float]) -> Obstacle:
    return Obstacle(
        name=name,
        position=point(position),
        shape_feature=finite_vector(feature, OBSTACLE_FEATURE_DIM, f"obstacle '{name}'").tolist(),
    )


def from_obstacle(msg: Obstacle) -> tuple[str, np.ndarray, np.ndarray]:
    """-> (name, position (3,), shape feature (5,)); ValueError on NaN or a wrong length."""
    what = f"obstacle '{msg.name}'"
    return (
        msg.name,
        from_point(msg.position, f"{what} position"),
        finite_vector(msg.shape_feature, OBSTACLE_FEATURE_DIM, f"{what} shape_feature"),
    )


def start_configurations(msgs: Sequence[JointState], with_grippers: bool) -> np.ndarray:
    """CheckFeasibility's start configurations -> (B, 12) (left 6, right 6) or, with grippers,
    (B, 14) in the action layout; joints are found by name (arm_joint_names)."""
    if not msgs:
        raise ValueError("no start configurations")
    names = JOINT_NAMES if with_grippers else [JOINT_NAMES[i] for i in ARM_JOINT_INDICES]
    rows = []
    for k, msg in enumerate(msgs):
        try:
            rows.append(from_joint_state(msg, names))
        except ValueError as exc:
            raise ValueError(f"start configuration {k}: {exc}") from exc
    return np.stack(rows)


# -- plans and perceived scenes (the planner node) --------------------------------------------


def plan_step(summary, velocity_limits: np.ndarray, speed: float) -> PlanStepMsg:
    """A svip.execution.remote.StepSummary -> svip_msgs/PlanStep; each planned joint path is
    timed at `speed` of the velocity limits (the executive re-plans it when the step runs)."""
    from svip.planning.tamp import LEARNED_SKILL
    from svip.primitives import timed

    learned = summary.kind == LEARNED_SKILL
    msg = PlanStepMsg(
        kind=PlanStepMsg.LEARNED_SKILL if learned else PlanStepMsg.MOTION_PRIMITIVE,
        action=summary.action,
        arguments=list(summary.arguments),
        subgoal=list(summary.subgoal),
    )
    for arm, path in summary.paths.items():
        msg.trajectories.append(joint_trajectory(arm, timed(path, 1.0, velocity_limits, speed)))
    return msg


def plan(
    goal: str,
    steps: Sequence[PlanStepMsg],
    planning_time: float,
    seconds: float = 0.0,
) -> PlanMsg:
    return PlanMsg(
        header=header(seconds),
        goal=goal,
        steps=list(steps),
        planning_time=float(planning_time),
    )


def perception(points_msg: PointCloud2, objects_msg: DetectedObjects, min_points: int = 8):
    """perception/points + perception/objects of one frame -> svip.perception.clouds.Perception."""
    from svip.execution.remote import perception_from_parts

    points, labels = from_cloud(points_msg, "perception/points")
    if labels is None:
        raise ValueError("perception/points has no 'label' field")
    return perception_from_parts(
        points,
        labels,
        from_detected_objects(objects_msg),
        from_stamp(points_msg.header.stamp),
        min_points,
    )
