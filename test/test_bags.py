"""Demonstration bags: written by svip.bags, read back by svip.bags and by rosbags' AnyReader."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from svip.bags import (
    BagError,
    DatasetIndexError,
    EpisodeWriter,
    GripperSample,
    IndexEntry,
    ObjectSample,
    RecordingConfig,
    index_entry,
    read_episode,
    read_index,
    write_index,
)
from svip.bags.imaging import Subsampling, depth_to_units
from svip.bags.index import bag_size
from svip.bags.layout import TOPIC_TYPES
from svip.bags.types import bag_typestore
from svip.bags.writer import RateGate

REPO = Path(__file__).resolve().parents[1]
STEPS, DT, CAMERA_HZ = 400, 0.02, 10.0
FULL_H, FULL_W = 480, 640
SOCKET_EXTENTS = np.array([0.03, 0.02, 0.01])
LABELS = {1: "peg", 2: "socket", 3: "left_gripper", 4: "right_gripper"}


@dataclass
class Synthetic:
    """The arrays a synthetic episode was written from."""

    times: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    commands: np.ndarray
    reward: np.ndarray
    peg: np.ndarray  # NaN at steps where the peg is "not seen"
    socket: np.ndarray
    grippers: dict[str, np.ndarray]
    openings: dict[str, np.ndarray]
    K: np.ndarray
    T_world_cam: np.ndarray
    depth_frames: list[np.ndarray]
    label_frames: list[np.ndarray]
    camera_steps: list[int]
    cloud_points: list[np.ndarray]
    cloud_labels: list[np.ndarray]


def top_camera() -> tuple[np.ndarray, np.ndarray]:
    K = np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking down at the table
    T[:3, 3] = (0.0, 0.6, 1.2)
    return K, T


def render(step: int, rng: np.random.Generator, noise_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A table plane seen from above with two moving boxes, optional depth noise, dropouts."""
    rows = np.arange(FULL_H)[:, None] * np.ones((1, FULL_W))
    depth = 1.2 + 0.0001 * rows
    labels = np.zeros((FULL_H, FULL_W), dtype=np.int32)
    c = 150 + step // 2
    for label, (r0, c0) in ((1, (120, c)), (2, (300, 520 - c // 2))):
        depth[r0 : r0 + 40, c0 : c0 + 90] -= 0.05 + 0.02 * label
        labels[r0 : r0 + 40, c0 : c0 + 90] = label
    depth = depth + rng.normal(0.0, noise_m, depth.shape) if noise_m else depth
    depth[rng.random(depth.shape) < 0.01] = np.nan  # missing pixels
    return depth, labels


def write_synthetic(
    path: Path, *, noise_m: float = 0.0, config: RecordingConfig | None = None
) -> Synthetic:
    rng = np.random.default_rng(7)
    times = np.arange(STEPS) * DT
    qpos = rng.normal(size=(STEPS, 14))
    qvel = rng.normal(size=(STEPS, 14))
    commands = qpos + 0.01
    reward = np.minimum(np.arange(STEPS) // 90, 4).astype(float)
    peg = np.column_stack([0.15 + 0.0 * times, 0.5 + 0.001 * times, 0.05 + 0.01 * times])
    peg[50:60] = np.nan
    socket = np.tile([-0.15, 0.5, 0.05], (STEPS, 1))
    grippers = {"left": rng.normal(size=(STEPS, 3)), "right": rng.normal(size=(STEPS, 3))}
    openings = {"left": rng.random(STEPS), "right": rng.random(STEPS)}
    K, T = top_camera()
    syn = Synthetic(
        times, qpos, qvel, commands, reward, peg, socket, grippers, openings, K, T,
        [], [], [], [], [],
    )  # fmt: skip
    with EpisodeWriter(
        path, setup="id", seed=11, label_names=LABELS, extra={"script": "v1"}, config=config
    ) as writer:
        for i, t in enumerate(times):
            box = ObjectSample(socket[i], SOCKET_EXTENTS, yaw=0.1 * i / STEPS, num_points=300)
            objects = {"socket": box} | ({} if np.isnan(peg[i, 0]) else {"peg": peg[i]})
            samples = {n: GripperSample(grippers[n][i], openings[n][i]) for n in grippers}
            writer.write_step(t, qpos[i], commands[i], objects, samples, reward[i], qvel=qvel[i])
            if writer.camera_due(t):
                depth, labels = render(i, rng, noise_m)
                assert writer.write_camera(t, depth, labels, K, T)
                syn.depth_frames.append(depth)
                syn.label_frames.append(labels)
                syn.camera_steps.append(i)
            if writer.cloud_due(t):
                points = rng.normal(size=(500 + i, 3))
                point_labels = rng.integers(0, 5, len(points))
                assert writer.write_cloud(t, points, point_labels)
                syn.cloud_points.append(points)
                syn.cloud_labels.append(point_labels)
        writer.set_success(True)
    return syn


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Synthetic]:
    bag = tmp_path_factory.mktemp("bags") / "episode_0000"
    return bag, write_synthetic(bag)


def test_round_trip_with_the_project_reader(recorded: tuple[Path, Synthetic]) -> None:
    bag, syn = recorded
    ep = read_episode(bag)
    cfg = RecordingConfig.load()
    assert (ep.meta.setup, ep.meta.seed, ep.meta.success) == ("id", 11, True)
    assert ep.meta.extra == {"script": "v1"}
    assert ep.joint_names == cfg.joint_names
    np.testing.assert_allclose(ep.times, syn.times, rtol=0, atol=1e-9)  # nanosecond stamps
    np.testing.assert_array_equal(ep.qpos, syn.qpos)
    np.testing.assert_array_equal(ep.qvel, syn.qvel)
    np.testing.assert_array_equal(ep.commands, syn.commands)
    np.testing.assert_array_equal(ep.reward, syn.reward)
    np.testing.assert_array_equal(ep.objects["peg"], syn.peg)  # NaN where not seen
    np.testing.assert_array_equal(ep.objects["socket"], syn.socket)
    np.testing.assert_array_equal(
        ep.object_half_extents["socket"], np.tile(SOCKET_EXTENTS, (STEPS, 1))
    )
    np.testing.assert_array_equal(ep.object_yaw["socket"], 0.1 * np.arange(STEPS) / STEPS)
    assert np.all(np.isnan(ep.object_half_extents["peg"])) and np.all(
        np.isnan(ep.object_yaw["peg"])
    )
    for name in ("left", "right"):
        np.testing.assert_array_equal(ep.grippers[name], syn.grippers[name])
        np.testing.assert_array_equal(ep.gripper_openings[name], syn.openings[name])
    assert "peg" not in ep.step(55).objects and "peg" in ep.step(60).objects


def test_camera_frames_round_trip(recorded: tuple[Path, Synthetic]) -> None:
    bag, syn = recorded
    cam = read_episode(bag).camera
    assert cam is not None
    assert syn.camera_steps == list(range(0, STEPS, 5))  # 10 Hz at 50 Hz steps
    np.testing.assert_allclose(cam.times, syn.times[syn.camera_steps], rtol=0, atol=1e-9)
    sub = Subsampling.between((FULL_H, FULL_W), (120, 160))
    expected_depth = np.stack([depth_to_units(sub.apply(d), 0.001) for d in syn.depth_frames])
    np.testing.assert_array_equal(cam.depth, expected_depth)
    np.testing.assert_array_equal(cam.labels, np.stack([sub.apply(x) for x in syn.label_frames]))
    assert cam.depth.dtype == np.uint16 and cam.labels.dtype == np.uint8
    assert cam.depth.shape == (80, 120, 160)
    np.testing.assert_allclose(cam.K, sub.intrinsics(syn.K))
    np.testing.assert_allclose(cam.T_world_cam, syn.T_world_cam, atol=1e-12)
    assert cam.label_names == LABELS
    metres = cam.depth_m(3)
    assert np.all(np.isnan(metres[cam.depth[3] == 0])) and np.any(cam.depth[3] == 0)
    assert np.nanmax(np.abs(metres - sub.apply(syn.depth_frames[3]))) <= 0.0005 + 1e-6
    assert cam.index_at(0.13) == 1


def test_clouds_round_trip(recorded: tuple[Path, Synthetic]) -> None:
    bag, syn = recorded
    clouds = read_episode(bag).clouds
    assert clouds is not None and clouds.num_frames == len(syn.cloud_points) == 16  # 2 Hz, 8 s
    for points, labels, want_points, want_labels in zip(
        clouds.points, clouds.labels, syn.cloud_points, syn.cloud_labels, strict=True
    ):
        np.testing.assert_array_equal(points, want_points.astype(np.float32))
        np.testing.assert_array_equal(labels, want_labels)


def test_independent_reader_sees_topics_and_counts(recorded: tuple[Path, Synthetic]) -> None:
    bag, syn = recorded
    cfg = RecordingConfig.load()
    expected = dict.fromkeys(("clock", "joint_states", "command", "reward"), STEPS)
    expected |= {"objects": STEPS, "grippers": STEPS, "tf_static": 1, "cloud": 16}
    expected |= {"depth": 80, "labels": 80, "camera_info": 80}
    with AnyReader([bag]) as reader:  # no typestore given: definitions come from the bag
        topics = reader.topics
        assert {cfg.topics[k]: (TOPIC_TYPES[k], n) for k, n in expected.items()} == {
            name: (info.msgtype, info.msgcount) for name, info in topics.items()
        }
        wanted = [c for c in reader.connections if c.topic == cfg.topics["objects"]]
        _, ns, raw = next(iter(reader.messages(connections=wanted)))
        msg = reader.deserialize(raw, "svip_msgs/msg/DetectedObjects")
        assert ns == 0 and [o.name for o in msg.objects] == ["socket", "peg"]
        assert msg.objects[1].position.x == syn.peg[0, 0]
        depth_conn = [c for c in reader.connections if c.topic == cfg.topics["depth"]]
        _, _, raw = next(iter(reader.messages(connections=depth_conn)))
        image = reader.deserialize(raw, "sensor_msgs/msg/Image")
        assert (image.encoding, image.height, image.width, image.step) == ("16UC1", 120, 160, 320)
        clock_conn = [c for c in reader.connections if c.topic == "/clock"]
        stamps = [reader.deserialize(r, "rosgraph_msgs/msg/Clock").clock for _, _, r in
                  reader.messages(connections=clock_conn)]  # fmt: skip
        assert [s.sec * 10**9 + s.nanosec for s in stamps] == [round(t * 1e9) for t in syn.times]


def test_bag_size_with_noisy_depth_is_a_few_megabytes(tmp_path: Path) -> None:
    bag = tmp_path / "noisy"
    write_synthetic(bag, noise_m=0.002)  # RealSense-like depth noise defeats compression most
    size = bag_size(bag)
    assert size < 4_000_000, f"bag of a 400-step episode is {size / 1e6:.2f} MB"


def test_uncompressed_bags_also_read(tmp_path: Path) -> None:
    config = RecordingConfig.load().with_overrides(compression="none")
    syn = write_synthetic(tmp_path / "plain", config=config)
    np.testing.assert_array_equal(read_episode(tmp_path / "plain").qpos, syn.qpos)


@pytest.mark.parametrize("keep", [0.5, 0.999, 0.0])
def test_truncated_bag_gives_bag_error_naming_the_bag(
    recorded: tuple[Path, Synthetic], tmp_path: Path, keep: float
) -> None:
    bag = tmp_path / "broken"
    shutil.copytree(recorded[0], bag)
    mcap = next(bag.glob("*.mcap"))
    with mcap.open("r+b") as f:
        f.truncate(int(mcap.stat().st_size * keep))
    with pytest.raises(BagError, match=str(bag)):
        read_episode(bag)


def test_corrupt_chunk_gives_bag_error(recorded: tuple[Path, Synthetic], tmp_path: Path) -> None:
    bag = tmp_path / "corrupt"
    shutil.copytree(recorded[0], bag)
    mcap = next(bag.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 256] = bytes(256)
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagError, match=str(bag)):
        read_episode(bag)


def test_non_bags_give_bag_error(tmp_path: Path) -> None:
    text_file = tmp_path / "notes.txt"
    text_file.write_text("not a bag")
    (tmp_path / "empty").mkdir()
    for path, why in (
        (tmp_path / "nowhere", "does not exist"),
        (text_file, "not a rosbag2 folder"),
        (tmp_path / "empty", "not a rosbag2 folder"),
    ):
        with pytest.raises(BagError, match=why) as info:
            read_episode(path)
        assert str(path) in str(info.value)
    assert issubclass(BagError, ValueError)


def test_missing_topic_gives_bag_error(recorded: tuple[Path, Synthetic], tmp_path: Path) -> None:
    """A bag with the episode metadata but only /clock (written by rosbags directly)."""
    source = json.loads(json.dumps(_custom_data(recorded[0])))
    bag = tmp_path / "clock_only"
    store = bag_typestore()
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/clock", "rosgraph_msgs/msg/Clock", typestore=store)
        clock = store.types["rosgraph_msgs/msg/Clock"](
            clock=store.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
        )
        writer.write(conn, 0, store.serialize_cdr(clock, "rosgraph_msgs/msg/Clock"))
        for key, value in source.items():
            writer.set_custom_data(key, value)
    with pytest.raises(BagError, match=r"missing topics .*/joint_states") as info:
        read_episode(bag)
    assert str(bag) in str(info.value)


def _custom_data(bag: Path) -> dict[str, str]:
    import yaml

    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return info["custom_data"]


def _write_steps(writer: EpisodeWriter, n: int) -> None:
    gripper = GripperSample(np.zeros(3), 1.0)
    for i in range(n):
        writer.write_step(i * DT, np.zeros(14), np.zeros(14), {}, {"left": gripper}, 0.0)


def test_exception_in_the_writer_leaves_no_bag(tmp_path: Path) -> None:
    bag = tmp_path / "episode_0001"
    with (
        pytest.raises(RuntimeError, match="simulated failure"),
        EpisodeWriter(bag, setup="id", seed=1) as writer,
    ):
        _write_steps(writer, 20)
        raise RuntimeError("simulated failure")
    assert list(tmp_path.iterdir()) == []


def test_killed_writer_leaves_no_complete_looking_bag(tmp_path: Path) -> None:
    bag = tmp_path / "episode_0002"
    script = textwrap.dedent(
        f"""
        import os
        import numpy as np
        from svip.bags import EpisodeWriter, GripperSample
        writer = EpisodeWriter({str(bag)!r}, setup="id", seed=2).open()
        for i in range(100):
            writer.write_step(i * 0.02, np.zeros(14), np.zeros(14), {{}},
                              {{"left": GripperSample(np.zeros(3), 1.0)}}, 0.0)
        os._exit(3)  # a crash: no close, no clean-up
        """
    )
    env = os.environ | {"PYTHONPATH": str(REPO / "src")}
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True)
    assert done.returncode == 3, done.stderr
    assert not bag.exists()
    leftovers = list(tmp_path.iterdir())
    assert [p.name for p in leftovers] == ["episode_0002.part"]
    with pytest.raises(BagError, match="unfinished recording"):
        read_episode(leftovers[0])
    with EpisodeWriter(bag, setup="id", seed=2) as writer:  # the stale part is replaced
        _write_steps(writer, 3)
    assert read_episode(bag).num_steps == 3
    assert [p.name for p in tmp_path.iterdir()] == ["episode_0002"]


def test_writer_refuses_to_overwrite_and_empty_episodes(tmp_path: Path) -> None:
    bag = tmp_path / "episode"
    with EpisodeWriter(bag, setup="id", seed=0) as writer:
        _write_steps(writer, 2)
    with pytest.raises(FileExistsError, match="exists"):
        EpisodeWriter(bag, setup="id", seed=0).open()
    with (
        pytest.raises(ValueError, match="no steps"),
        EpisodeWriter(tmp_path / "empty", setup="id", seed=0),
    ):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode"]


def test_writer_rejects_bad_input_and_stays_usable(tmp_path: Path) -> None:
    K, T = top_camera()
    depth, labels = np.ones((FULL_H, FULL_W)), np.zeros((FULL_H, FULL_W), dtype=np.int32)
    grip = {"left": GripperSample(np.zeros(3), 1.0)}
    bad_box = ObjectSample(np.zeros(3), half_extents=np.array([0.1, np.nan, 0.1]))
    moved = T.copy()
    moved[0, 3] += 0.01
    with EpisodeWriter(tmp_path / "ep", setup="id", seed=0, camera_rate_hz=50) as w:
        w.write_step(0.0, np.zeros(14), np.zeros(14), {}, grip, 0.0)
        w.write_camera(0.0, depth, labels, K, T)
        bad_steps = [
            ((0.02, np.zeros(13), np.zeros(14), {}, grip, 0.0), "qpos: expected 14"),
            ((0.02, np.zeros(14), np.full(14, np.nan), {}, grip, 0.0), "command: contains NaN"),
            ((0.0, np.zeros(14), np.zeros(14), {}, grip, 0.0), "not after the previous step"),
            ((0.02, np.zeros(14), np.zeros(14), {"peg": [0, 0]}, grip, 0.0), "'peg' position"),
            ((0.02, np.zeros(14), np.zeros(14), {}, grip, np.inf), "reward"),
            ((0.02, np.zeros(14), np.zeros(14), {"peg": bad_box}, grip, 0.0), "half_extents"),
        ]
        for args, message in bad_steps:
            with pytest.raises(ValueError, match=message):
                w.write_step(*args)
        bad_frames = [
            ((depth, labels + 300, K, T), r"0\.\.255"),
            ((depth[:, :500], labels, K, T), "same"),
            ((np.ones((FULL_H, 500)), np.zeros((FULL_H, 500), np.int32), K, T), "multiple"),
            ((depth, labels, K, moved), "changed"),
            ((depth, labels.astype(float), K, T), "integers"),
        ]
        for i, (args, message) in enumerate(bad_frames):
            with pytest.raises(ValueError, match=message):
                w.write_camera(0.02 * (i + 1), *args)
        w.write_step(0.02, np.zeros(14), np.zeros(14), {}, grip, 1.0)
    ep = read_episode(tmp_path / "ep")
    assert ep.num_steps == 2 and ep.camera is not None and ep.camera.num_frames == 1


@settings(max_examples=40, deadline=None)
@given(rate=st.floats(0.5, 50.0), steps=st.integers(1, 400))
def test_rate_gate_takes_the_first_step_at_or_after_each_tick(rate: float, steps: int) -> None:
    gate = RateGate(rate)
    taken = []
    for i in range(steps):
        if gate.due(i * DT):
            gate.mark(i * DT)
            taken.append(i)
    ticks = np.arange(0.0, (steps - 1) * DT + 1e-6 + 1e-9, 1.0 / rate)
    step_times = np.arange(steps) * DT
    expected = sorted({int(np.argmax(step_times >= tick - 1e-6)) for tick in ticks})
    assert taken == expected


@settings(max_examples=30, deadline=None)
@given(
    step=st.tuples(st.integers(1, 6), st.integers(1, 6)),
    pixel=st.tuples(st.integers(0, 59), st.integers(0, 79)),
)
def test_subsampled_intrinsics_keep_each_pixel_on_its_ray(
    step: tuple[int, int], pixel: tuple[int, int]
) -> None:
    K, _ = top_camera()
    sub = Subsampling.between((60 * step[0], 80 * step[1]), (60, 80))
    v, u = pixel
    full_u, full_v = step[1] * u + sub.offset[1], step[0] * v + sub.offset[0]
    ray_small = np.linalg.solve(sub.intrinsics(K), [u, v, 1.0])
    ray_full = np.linalg.solve(K, [full_u, full_v, 1.0])
    np.testing.assert_allclose(ray_small, ray_full, atol=1e-12)
    image = np.arange(60 * step[0] * 80 * step[1]).reshape(60 * step[0], 80 * step[1])
    assert sub.apply(image)[v, u] == image[full_v, full_u]


def test_depth_units_round_and_mark_missing() -> None:
    depth = np.array([0.0, -1.0, np.nan, np.inf, 0.0004, 0.0006, 1.2344, 1.2346, 70.0])
    np.testing.assert_array_equal(depth_to_units(depth, 0.001), [0, 0, 0, 0, 0, 1, 1234, 1235, 0])


def test_svip_msgs_types_round_trip() -> None:
    store = bag_typestore()
    t = store.types
    stamp = t["builtin_interfaces/msg/Time"](sec=3, nanosec=5)
    header = t["std_msgs/msg/Header"](stamp=stamp, frame_id="world")
    point = t["geometry_msgs/msg/Point"](x=0.1, y=0.5, z=0.05)
    extents = t["geometry_msgs/msg/Vector3"](x=0.06, y=0.01, z=0.01)
    obj = t["svip_msgs/msg/DetectedObject"](
        header=header, name="peg", position=point, half_extents=extents, yaw=0.3, num_points=42
    )
    objects = t["svip_msgs/msg/DetectedObjects"](header=header, objects=[obj, obj])
    gripper = t["svip_msgs/msg/GripperState"](
        header=header, name="right", position=point, opening=0.7
    )
    step = t["svip_msgs/msg/PlanStep"](
        kind=t["svip_msgs/msg/PlanStep"].LEARNED_SKILL,
        action="insertion",
        arguments=["h_left", "h_right", "peg", "socket"],
        trajectories=[],
        subgoal=["(Contact peg socket)"],
        timeout=5.0,
    )
    grippers = t["svip_msgs/msg/GripperStates"](header=header, grippers=[gripper])
    for msg, name in (
        (objects, "svip_msgs/msg/DetectedObjects"),
        (grippers, "svip_msgs/msg/GripperStates"),
        (step, "svip_msgs/msg/PlanStep"),
    ):
        back = store.deserialize_cdr(store.serialize_cdr(msg, name), name)
        assert back == msg, name
    assert t["svip_msgs/msg/PlanStep"].LEARNED_SKILL == 1
    msg_files = sorted(p.stem for p in (REPO / "svip_msgs" / "msg").glob("*.msg"))
    assert all(f"svip_msgs/msg/{n}" in store.types for n in msg_files)


def test_svip_msgs_hashes_match_rosidl_where_built() -> None:
    """The bag's type hashes equal those rosidl generated for the installed svip_msgs."""
    share = Path(sys.prefix) / "share" / "svip_msgs" / "msg"
    generated = sorted(share.glob("*.json"))
    if not generated:
        pytest.skip("svip_msgs is not built into this environment")
    store = bag_typestore()
    for path in generated:
        rosidl = json.loads(path.read_text())["type_hashes"][0]["hash_string"]
        assert store.hash_rihs01(f"svip_msgs/msg/{path.stem}") == rosidl, path.stem


def test_index_round_trip_and_errors(recorded: tuple[Path, Synthetic], tmp_path: Path) -> None:
    shutil.copytree(recorded[0], tmp_path / "episode_0000")
    entry = index_entry(tmp_path / "episode_0000")
    assert entry == IndexEntry(
        file="episode_0000", setup="id", seed=11, success=True, steps=STEPS,
        size_bytes=bag_size(tmp_path / "episode_0000"),
    )  # fmt: skip
    index = write_index(tmp_path, [entry])
    assert index.name == "index.json"
    assert read_index(tmp_path) == [entry]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode_0000", "index.json"]
    with pytest.raises(ValueError, match="more than once"):
        write_index(tmp_path, [entry, entry])
    assert read_index(tmp_path) == [entry]  # a refused write leaves the old index
    ghost = IndexEntry("episode_0009", "id", 9, True, 400, 1)
    write_index(tmp_path, [entry, ghost])
    with pytest.raises(DatasetIndexError, match=r"missing.*episode_0009"):
        read_index(tmp_path)
    assert len(read_index(tmp_path, check_files=False)) == 2
    index.write_text('{"format": "svip-dataset-index/1", "episodes": [{"file": 3}]}')
    with pytest.raises(DatasetIndexError, match="episode 0"):
        read_index(tmp_path)
    index.write_text("{not json")
    with pytest.raises(DatasetIndexError, match=str(index)):
        read_index(tmp_path)
