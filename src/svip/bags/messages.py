"""Episode data to and from ROS 2 message objects of the bag typestore (no ROS needed).

Builders take numpy arrays and return message instances ready for `serialize_cdr`; parsers
take deserialized messages and return numpy arrays.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from rosbags.typesys.store import Typestore
from scipy.spatial.transform import Rotation

from svip.bags.episode import GripperSample, ObjectSample
from svip.bags.ros_time import ns_to_sec_nanosec, sec_nanosec_to_ns

IMAGE_DTYPES = {"16UC1": np.dtype("<u2"), "mono8": np.dtype("u1"), "mono16": np.dtype("<u2")}
CLOUD_FIELDS = (("x", 0), ("y", 4), ("z", 8))
CLOUD_LABEL_OFFSET = 12
CLOUD_POINT_STEP = 16
CLOUD_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "<u4")])


def stamp(store: Typestore, ns: int) -> object:
    sec, nanosec = ns_to_sec_nanosec(ns)
    return store.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def header(store: Typestore, ns: int, frame_id: str) -> object:
    return store.types["std_msgs/msg/Header"](stamp=stamp(store, ns), frame_id=frame_id)


def header_ns(msg: object) -> int:
    """The header stamp of a message, in nanoseconds."""
    return sec_nanosec_to_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)


def point(store: Typestore, xyz: np.ndarray) -> object:
    return store.types["geometry_msgs/msg/Point"](x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def clock_msg(store: Typestore, ns: int) -> object:
    return store.types["rosgraph_msgs/msg/Clock"](clock=stamp(store, ns))


def joint_state_msg(
    store: Typestore, ns: int, names: Sequence[str], qpos: np.ndarray, qvel: np.ndarray | None
) -> object:
    velocity = np.empty(0) if qvel is None else qvel
    return store.types["sensor_msgs/msg/JointState"](
        header=header(store, ns, ""),
        name=list(names),
        position=np.asarray(qpos, dtype=np.float64),
        velocity=np.asarray(velocity, dtype=np.float64),
        effort=np.empty(0, dtype=np.float64),
    )


def command_msg(store: Typestore, command: np.ndarray, label: str = "action") -> object:
    dim = store.types["std_msgs/msg/MultiArrayDimension"](
        label=label, size=len(command), stride=len(command)
    )
    layout = store.types["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0)
    return store.types["std_msgs/msg/Float64MultiArray"](
        layout=layout, data=np.asarray(command, dtype=np.float64)
    )


def float64_msg(store: Typestore, value: float) -> object:
    return store.types["std_msgs/msg/Float64"](data=float(value))


def detected_objects_msg(
    store: Typestore, ns: int, frame_id: str, objects: Mapping[str, ObjectSample]
) -> object:
    """svip_msgs/DetectedObjects holding the centres p_O and boxes (NaN where not known)."""
    detected = store.types["svip_msgs/msg/DetectedObject"]
    vector = store.types["geometry_msgs/msg/Vector3"]
    items = []
    for name, sample in objects.items():
        extents = np.full(3, np.nan) if sample.half_extents is None else sample.half_extents
        item = detected(
            header=header(store, ns, frame_id),
            name=name,
            position=point(store, sample.position),
            half_extents=vector(x=float(extents[0]), y=float(extents[1]), z=float(extents[2])),
            yaw=math.nan if sample.yaw is None else float(sample.yaw),
            num_points=int(sample.num_points),
        )
        items.append(item)
    return store.types["svip_msgs/msg/DetectedObjects"](
        header=header(store, ns, frame_id), objects=items
    )


def gripper_states_msg(
    store: Typestore, ns: int, frame_id: str, grippers: Mapping[str, GripperSample]
) -> object:
    """svip_msgs/GripperStates holding the centres p_H and openings."""
    state = store.types["svip_msgs/msg/GripperState"]
    items = [
        state(
            header=header(store, ns, frame_id),
            name=name,
            position=point(store, sample.position),
            opening=float(sample.opening),
        )
        for name, sample in grippers.items()
    ]
    return store.types["svip_msgs/msg/GripperStates"](
        header=header(store, ns, frame_id), grippers=items
    )


def image_msg(store: Typestore, ns: int, frame_id: str, image: np.ndarray, encoding: str) -> object:
    """sensor_msgs/Image of a single-channel integer image (little-endian)."""
    dtype = IMAGE_DTYPES[encoding]
    pixels = np.ascontiguousarray(image, dtype=dtype)
    height, width = pixels.shape
    return store.types["sensor_msgs/msg/Image"](
        header=header(store, ns, frame_id),
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=0,
        step=width * dtype.itemsize,
        data=pixels.reshape(-1).view(np.uint8),
    )


def image_array(msg: object) -> np.ndarray:
    """The pixels of a single-channel sensor_msgs/Image as an (H, W) array."""
    if msg.encoding not in IMAGE_DTYPES:
        raise ValueError(f"unsupported image encoding {msg.encoding!r}")
    dtype = IMAGE_DTYPES[msg.encoding]
    if msg.is_bigendian:
        dtype = dtype.newbyteorder(">")
    expected = msg.height * msg.width * dtype.itemsize
    if msg.step != msg.width * dtype.itemsize or len(msg.data) != expected:
        raise ValueError(
            f"image {msg.height}x{msg.width} {msg.encoding}: {len(msg.data)} bytes, "
            f"step {msg.step}, expected {expected} bytes"
        )
    pixels = np.frombuffer(np.asarray(msg.data, dtype=np.uint8).tobytes(), dtype=dtype)
    return pixels.reshape(msg.height, msg.width).astype(dtype.newbyteorder("="))


def camera_info_msg(
    store: Typestore, ns: int, frame_id: str, K: np.ndarray, height: int, width: int
) -> object:
    """sensor_msgs/CameraInfo of an ideal pinhole camera (no distortion)."""
    projection = np.zeros((3, 4))
    projection[:, :3] = K
    roi = store.types["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    return store.types["sensor_msgs/msg/CameraInfo"](
        header=header(store, ns, frame_id),
        height=height,
        width=width,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=np.asarray(K, dtype=np.float64).reshape(9),
        r=np.eye(3).reshape(9),
        p=projection.reshape(12),
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


def camera_info_K(msg: object) -> np.ndarray:
    return np.asarray(msg.k, dtype=np.float64).reshape(3, 3)


def transform_msg(store: Typestore, ns: int, parent: str, child: str, T: np.ndarray) -> object:
    """tf2_msgs/TFMessage with one transform: the pose T (4x4) of `child` in `parent`."""
    qx, qy, qz, qw = Rotation.from_matrix(T[:3, :3]).as_quat()
    translation = store.types["geometry_msgs/msg/Vector3"](
        x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])
    )
    rotation = store.types["geometry_msgs/msg/Quaternion"](
        x=float(qx), y=float(qy), z=float(qz), w=float(qw)
    )
    transform = store.types["geometry_msgs/msg/TransformStamped"](
        header=header(store, ns, parent),
        child_frame_id=child,
        transform=store.types["geometry_msgs/msg/Transform"](
            translation=translation, rotation=rotation
        ),
    )
    return store.types["tf2_msgs/msg/TFMessage"](transforms=[transform])


def transform_matrix(transform: object) -> np.ndarray:
    """The 4x4 matrix of a geometry_msgs/TransformStamped."""
    t, q = transform.transform.translation, transform.transform.rotation
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    matrix[:3, 3] = (t.x, t.y, t.z)
    return matrix


def cloud_msg(
    store: Typestore, ns: int, frame_id: str, points: np.ndarray, labels: np.ndarray
) -> object:
    """sensor_msgs/PointCloud2 (unorganized): float32 x, y, z and a uint32 `label` per point."""
    field = store.types["sensor_msgs/msg/PointField"]
    fields = [field(name=n, offset=o, datatype=field.FLOAT32, count=1) for n, o in CLOUD_FIELDS]
    fields.append(field(name="label", offset=CLOUD_LABEL_OFFSET, datatype=field.UINT32, count=1))
    packed = np.empty(len(points), dtype=CLOUD_DTYPE)
    for axis, name in enumerate("xyz"):
        packed[name] = points[:, axis]
    packed["label"] = labels
    return store.types["sensor_msgs/msg/PointCloud2"](
        header=header(store, ns, frame_id),
        height=1,
        width=len(points),
        fields=fields,
        is_bigendian=False,
        point_step=CLOUD_POINT_STEP,
        row_step=CLOUD_POINT_STEP * len(points),
        data=packed.view(np.uint8).reshape(-1),
        is_dense=True,
    )


def cloud_arrays(msg: object) -> tuple[np.ndarray, np.ndarray]:
    """(points (N, 3) float32, labels (N,) uint32) of a PointCloud2 written by `cloud_msg`."""
    layout = [(f.name, f.offset) for f in msg.fields]
    expected = [*CLOUD_FIELDS, ("label", CLOUD_LABEL_OFFSET)]
    if layout != expected or msg.point_step != CLOUD_POINT_STEP:
        raise ValueError(f"unexpected point cloud layout {layout}, point_step {msg.point_step}")
    count = msg.height * msg.width
    data = np.asarray(msg.data, dtype=np.uint8)
    if len(data) != count * CLOUD_POINT_STEP:
        raise ValueError(f"point cloud of {count} points holds {len(data)} bytes")
    packed = data.view(CLOUD_DTYPE)
    points = np.stack([packed["x"], packed["y"], packed["z"]], axis=1)
    return points, packed["label"].copy()
