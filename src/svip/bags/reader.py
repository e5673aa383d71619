"""read_episode: a demonstration bag written by EpisodeWriter back into an Episode.

Anything that keeps a bag from being read whole (not a bag folder, an unfinished recording,
a truncated or corrupt mcap file, a missing topic, counts that disagree) gives a BagError
whose message names the bag and what is wrong.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rosbags.rosbag2 import Reader

from svip.bags import messages as m
from svip.bags.episode import CameraFrames, CloudFrames, Episode, EpisodeMeta
from svip.bags.layout import (
    BAG_FORMAT,
    CAMERA_TOPICS,
    META_KEYS,
    PART_SUFFIX,
    STEP_TOPICS,
    TOPIC_TYPES,
)
from svip.bags.ros_time import ns_to_seconds
from svip.bags.types import bag_typestore
from svip.files import FileError

Stamped = list[tuple[int, Any]]
MCAP_SUFFIX = ".mcap"
ROSBAG2_RECORD = "rosbag2"  # the MCAP metadata record rosbag2 keeps the bag's metadata in


class BagError(FileError):
    """A bag cannot be read as an episode; the message names the bag and the problem."""


def read_episode(path: str | Path) -> Episode:
    """Read the episode recorded in `path`: a rosbag2 folder, or a bare .mcap file (one of
    ours copied out of its folder, or one another tool wrote with the same topics)."""
    bag = Path(path)
    custom = read_custom_data(bag)
    topics = _recorded_topics(bag, custom)
    stamped = _read_messages(bag, topics)
    return _assemble(bag, custom, stamped)


def is_mcap_file(path: Path) -> bool:
    return path.is_file() and path.suffix == MCAP_SUFFIX


def read_custom_data(bag: Path) -> dict[str, str]:
    """The svip custom data of a bag: its metadata.yaml's (checks that the folder is a bag),
    or a bare .mcap file's (see mcap_custom_data)."""
    if not bag.exists():
        raise BagError(f"{bag}: does not exist")
    if bag.name.endswith(PART_SUFFIX):
        raise BagError(f"{bag}: an unfinished recording (a '{PART_SUFFIX}' folder), not a bag")
    if is_mcap_file(bag):
        return _checked_custom(bag, mcap_custom_data(bag), "its rosbag2 metadata record")
    metadata_file = bag / "metadata.yaml"
    if not bag.is_dir() or not metadata_file.is_file():
        raise BagError(f"{bag}: not a rosbag2 folder (no metadata.yaml) nor an .mcap file")
    try:
        info = yaml.safe_load(metadata_file.read_text())["rosbag2_bagfile_information"]
    except (yaml.YAMLError, OSError, UnicodeDecodeError, TypeError, KeyError) as exc:
        raise BagError(f"{bag}: unreadable metadata.yaml ({type(exc).__name__}: {exc})") from exc
    return _checked_custom(bag, info.get("custom_data") or {}, "metadata.yaml")


def _checked_custom(bag: Path, custom: dict[str, str], source: str) -> dict[str, str]:
    if custom.get(META_KEYS["format"]) != BAG_FORMAT:
        raise BagError(f"{bag}: not an svip episode bag (custom data lacks {BAG_FORMAT!r})")
    if missing := [key for key in META_KEYS.values() if key not in custom]:
        raise BagError(f"{bag}: {source} lacks the custom data {missing}")
    return custom


def mcap_custom_data(bag: Path) -> dict[str, str]:
    """A bare .mcap file's svip custom data. rosbag2 (and rosbags, which writes our bags) keeps
    the bag's metadata inside the file too, as the metadata record 'rosbag2'; a file another
    tool wrote has none, and is read as a recording of config/recording.yaml's topics (its
    steps counted, setup and seed unknown, the project's labels and depth scale)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with bag.open("rb") as f:
            records = {r.name: r.metadata for r in make_reader(f).iter_metadata()}
    except (McapError, OSError, ValueError, EOFError) as exc:
        raise BagError(f"{bag}: cannot read the .mcap file ({type(exc).__name__}: {exc})") from exc
    serialized = records.get(ROSBAG2_RECORD, {}).get("serialized_metadata")
    if serialized:
        try:
            info = yaml.safe_load(serialized)
        except yaml.YAMLError as exc:
            raise BagError(f"{bag}: unreadable rosbag2 metadata record ({exc})") from exc
        custom = (info or {}).get("custom_data") or {}
        if custom.get(META_KEYS["format"]) == BAG_FORMAT:
            return custom
    return _foreign_custom(bag)


def _foreign_custom(bag: Path) -> dict[str, str]:
    """The custom data of a recording without ours: recording.yaml's topics, the steps its
    /joint_states messages count, the project's labels and depth scale."""
    from svip.bags.settings import RecordingConfig
    from svip.cell.objects import object_registry
    from svip.perception.labels import label_names

    config = RecordingConfig.load()
    try:
        with Reader(bag) as reader:
            steps = sum(
                c.msgcount for c in reader.connections if c.topic == config.topics["joint_states"]
            )
    except Exception as exc:  # a file rosbags cannot index is damaged
        raise BagError(f"{bag}: cannot read the .mcap file ({type(exc).__name__}: {exc})") from exc
    names = label_names(object_registry())
    return {
        META_KEYS["format"]: BAG_FORMAT,
        META_KEYS["setup"]: "",
        META_KEYS["seed"]: "0",
        META_KEYS["success"]: "false",
        META_KEYS["steps"]: str(steps),
        META_KEYS["depth_scale"]: repr(config.depth_scale),
        META_KEYS["label_names"]: json.dumps({str(k): v for k, v in names.items()}),
        META_KEYS["extra"]: json.dumps({"source": "a recording without svip metadata"}),
        META_KEYS["topics"]: json.dumps(config.topics),
    }


def _recorded_topics(bag: Path, custom: dict[str, str]) -> dict[str, str]:
    try:
        topics = json.loads(custom[META_KEYS["topics"]])
    except json.JSONDecodeError as exc:
        raise BagError(f"{bag}: bad topic table in metadata.yaml: {exc}") from exc
    if missing := [key for key in TOPIC_TYPES if key not in topics]:
        raise BagError(f"{bag}: topic table lacks {missing}")
    return {key: topics[key] for key in TOPIC_TYPES}


def _read_messages(bag: Path, topics: dict[str, str]) -> dict[str, Stamped]:
    """Deserialized messages per topic key, in log-time order, checked against the counts."""
    store = bag_typestore()
    key_of = {topic: key for key, topic in topics.items()}
    stamped: dict[str, Stamped] = defaultdict(list)
    try:
        with Reader(bag) as reader:
            connections = {c.topic: c for c in reader.connections if c.topic in key_of}
            _check_connections(bag, topics, connections)
            expected = {key_of[c.topic]: c.msgcount for c in connections.values()}
            for conn, ns, raw in reader.messages(list(connections.values())):
                stamped[key_of[conn.topic]].append((ns, store.deserialize_cdr(raw, conn.msgtype)))
    except BagError:
        raise
    except Exception as exc:  # any failure to decode means the bag is damaged
        files = bag.name if bag.is_file() else ", ".join(sorted(p.name for p in bag.glob("*.mcap")))
        files = files or "no .mcap file"
        raise BagError(f"{bag}: cannot read {files} ({type(exc).__name__}: {exc})") from exc
    for key, count in expected.items():
        if len(stamped[key]) != count:
            raise BagError(
                f"{bag}: topic {topics[key]} holds {len(stamped[key])} messages, the metadata "
                f"says {count} (truncated or corrupt bag)"
            )
    return stamped


def _check_connections(bag: Path, topics: dict[str, str], connections: dict[str, Any]) -> None:
    if missing := [topics[k] for k in STEP_TOPICS if topics[k] not in connections]:
        raise BagError(f"{bag}: missing topics {missing}")
    for key, topic in topics.items():
        conn = connections.get(topic)
        if conn is not None and conn.msgtype != TOPIC_TYPES[key]:
            raise BagError(
                f"{bag}: topic {topic} has type {conn.msgtype}, expected {TOPIC_TYPES[key]}"
            )


def _assemble(bag: Path, custom: dict[str, str], stamped: dict[str, Stamped]) -> Episode:
    stamps = _step_stamps(bag, stamped)
    steps = len(stamps)
    if steps == 0:
        raise BagError(f"{bag}: holds no steps")
    if str(steps) != custom[META_KEYS["steps"]]:
        raise BagError(f"{bag}: {steps} steps recorded, metadata says {custom[META_KEYS['steps']]}")
    joint_msgs = [msg for _, msg in stamped["joint_states"]]
    names = tuple(joint_msgs[0].name)
    if any(tuple(msg.name) != names for msg in joint_msgs):
        raise BagError(f"{bag}: joint names change within /joint_states")
    object_lists = [msg.objects for _, msg in stamped["objects"]]
    objects = _named_series(object_lists, lambda o: _xyz(o.position), 3)
    extents = _named_series(object_lists, lambda o: _xyz(o.half_extents), 3)
    yaws = _named_series(object_lists, lambda o: np.array([o.yaw]), 1)
    gripper_lists = [msg.grippers for _, msg in stamped["grippers"]]
    grippers = _named_series(gripper_lists, lambda g: _xyz(g.position), 3)
    openings = _named_series(gripper_lists, lambda g: np.array([g.opening]), 1)
    return Episode(
        meta=_meta(bag, custom),
        joint_names=names,
        times=np.array([ns_to_seconds(ns) for ns in stamps]),
        qpos=np.stack([np.asarray(msg.position, dtype=np.float64) for msg in joint_msgs]),
        commands=np.stack(
            [np.asarray(msg.data, dtype=np.float64) for _, msg in stamped["command"]]
        ),
        reward=np.array([msg.data for _, msg in stamped["reward"]], dtype=np.float64),
        objects=objects,
        object_half_extents=extents,
        object_yaw={name: values[:, 0] for name, values in yaws.items()},
        grippers=grippers,
        gripper_openings={name: values[:, 0] for name, values in openings.items()},
        qvel=_velocities(joint_msgs, len(names)),
        camera=_camera(bag, custom, stamped),
        clouds=_clouds(bag, stamped["cloud"]),
    )


def _step_stamps(bag: Path, stamped: dict[str, Stamped]) -> list[int]:
    """The log times of the steps; every per-step topic must have one message per step."""
    reference = [ns for ns, _ in stamped["joint_states"]]
    for key in STEP_TOPICS:
        if [ns for ns, _ in stamped[key]] != reference:
            raise BagError(
                f"{bag}: topic key '{key}' has {len(stamped[key])} messages that do not line up "
                f"with the {len(reference)} /joint_states messages"
            )
    return reference


def _xyz(point: Any) -> np.ndarray:
    return np.array([point.x, point.y, point.z])


def _named_series(
    per_step: Sequence[Sequence[Any]], value: Callable[[Any], np.ndarray], width: int
) -> dict[str, np.ndarray]:
    """Per-name (T, width) arrays from per-step lists of named items; NaN where absent."""
    series: dict[str, np.ndarray] = {}
    for step, items in enumerate(per_step):
        for item in items:
            if item.name not in series:
                series[item.name] = np.full((len(per_step), width), np.nan)
            series[item.name][step] = value(item)
    return series


def _velocities(joint_msgs: list[Any], joints: int) -> np.ndarray | None:
    if all(len(msg.velocity) == 0 for msg in joint_msgs):
        return None
    qvel = np.full((len(joint_msgs), joints), np.nan)
    for step, msg in enumerate(joint_msgs):
        if len(msg.velocity) == joints:
            qvel[step] = msg.velocity
    return qvel


def _meta(bag: Path, custom: dict[str, str]) -> EpisodeMeta:
    try:
        return EpisodeMeta(
            setup=custom[META_KEYS["setup"]],
            seed=int(custom[META_KEYS["seed"]]),
            success={"true": True, "false": False}[custom[META_KEYS["success"]]],
            extra=dict(json.loads(custom[META_KEYS["extra"]])),
        )
    except (ValueError, KeyError, TypeError) as exc:
        raise BagError(f"{bag}: bad episode metadata ({type(exc).__name__}: {exc})") from exc


def _camera(bag: Path, custom: dict[str, str], stamped: dict[str, Stamped]) -> CameraFrames | None:
    counts = {key: len(stamped[key]) for key in CAMERA_TOPICS}
    if not any(counts.values()):
        return None
    times = [ns for ns, _ in stamped["depth"]]
    if any([ns for ns, _ in stamped[key]] != times for key in CAMERA_TOPICS):
        raise BagError(f"{bag}: camera topics do not line up: {counts}")
    if not stamped["tf_static"]:
        raise BagError(f"{bag}: camera frames but no camera pose on /tf_static")
    camera_frame = stamped["depth"][0][1].header.frame_id
    poses = [t for _, msg in stamped["tf_static"] for t in msg.transforms]
    pose = next((t for t in poses if t.child_frame_id == camera_frame), None)
    if pose is None:
        raise BagError(f"{bag}: /tf_static has no transform to the camera frame {camera_frame!r}")
    try:
        depth = np.stack([m.image_array(msg) for _, msg in stamped["depth"]])
        labels = np.stack([m.image_array(msg) for _, msg in stamped["labels"]])
        label_names = {int(k): v for k, v in json.loads(custom[META_KEYS["label_names"]]).items()}
        return CameraFrames(
            times=np.array([ns_to_seconds(ns) for ns in times]),
            depth=depth,
            labels=labels,
            K=m.camera_info_K(stamped["camera_info"][0][1]),
            T_world_cam=m.transform_matrix(pose),
            depth_scale=float(custom[META_KEYS["depth_scale"]]),
            label_names=label_names,
        )
    except ValueError as exc:
        raise BagError(f"{bag}: bad camera frames ({exc})") from exc


def _clouds(bag: Path, stamped: Stamped) -> CloudFrames | None:
    if not stamped:
        return None
    try:
        arrays = [m.cloud_arrays(msg) for _, msg in stamped]
    except ValueError as exc:
        raise BagError(f"{bag}: bad point cloud ({exc})") from exc
    return CloudFrames(
        times=np.array([ns_to_seconds(ns) for ns, _ in stamped]),
        points=tuple(points for points, _ in arrays),
        labels=tuple(labels for _, labels in arrays),
    )
