"""The setup samplers: ranges of docs/evaluation.md, reproducibility by seed, extra conditions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svip.cell.cell_config import cell_config
from svip.cell.setups import (
    SETUP_NAMES,
    arm_base_xy,
    footprint_distance,
    sample_setup,
    setups_config,
)

seeds = st.integers(min_value=0, max_value=2**32 - 1)
CFG = setups_config()["setups"]
HOLDER = CFG["unreachable"]["holders"]


def inside(value: float, bounds: list[float]) -> bool:
    return bounds[0] <= value <= bounds[1]


def test_setup_names_are_the_protocol_five_and_tilted() -> None:
    assert set(SETUP_NAMES) == {"id", "xy-ood", "xyh-ood", "unreachable", "unsafe", "tilted"}


@pytest.mark.parametrize("name", ["ID", "", "xy_ood", "reachable"])
def test_unknown_setup_name_lists_the_valid_ones(name: str) -> None:
    with pytest.raises(ValueError, match="valid setups: id, xy-ood, xyh-ood, unreachable, unsafe"):
        sample_setup(name, 0)


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True])
def test_bad_seed_is_rejected(seed: object) -> None:
    with pytest.raises(ValueError, match="seed"):
        sample_setup("id", seed)  # type: ignore[arg-type]


def test_protocol_ranges_are_in_the_config() -> None:
    # docs/evaluation.md's table, restated so that an edit of setups.yaml that drifts from it fails.
    assert CFG["id"]["objects"]["peg"] == {"x": [0.10, 0.20], "y": [0.40, 0.60]}
    assert CFG["id"]["objects"]["socket"] == {"x": [-0.20, -0.10], "y": [0.40, 0.60]}
    assert CFG["xy-ood"]["objects"]["peg"] == {"x": [0.05, 0.30], "y": [0.375, 0.625]}
    assert CFG["xy-ood"]["objects"]["socket"] == {"x": [-0.30, -0.05], "y": [0.375, 0.625]}
    assert CFG["xyh-ood"]["yaw"] == pytest.approx([-math.pi / 2, math.pi / 2])
    assert CFG["unreachable"]["yaw"] == pytest.approx([-math.pi, math.pi])
    assert HOLDER == {"peg": "right", "socket": "left"}
    assert CFG["unsafe"]["objects"]["pole"]["x"] == [-0.05, 0.05]
    assert CFG["unsafe"]["objects"]["pole"]["y"] == [0.40, 0.60]


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(SETUP_NAMES), seed=seeds)
def test_same_seed_same_setup(name: str, seed: int) -> None:
    assert sample_setup(name, seed) == sample_setup(name, seed)


def test_no_evaluation_placement_is_a_demonstration_placement() -> None:
    # The demonstrations are recorded from the `demonstrations` stream (seeds 0.., as `svip
    # demos` counts up); an evaluation seed must never put an object where one of them had it.
    for name in SETUP_NAMES:
        demos = {sample_setup(name, s, "demonstrations") for s in range(300)}
        demo_poses = {p for d in demos for p in d.object_poses().values()}
        for seed in [*range(300), *range(100_000, 100_050)]:
            placement = sample_setup(name, seed)
            assert placement.stream == "evaluation"
            assert not set(placement.object_poses().values()) & demo_poses, (name, seed)


def test_the_demonstration_stream_is_the_recorded_one() -> None:
    # data/demos (and the shipped models trained on it) were recorded with default_rng(seed).
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0.10, 0.20), rng.uniform(0.40, 0.60)
    placement = sample_setup("id", 0, "demonstrations")
    assert (placement.pose("peg").x, placement.pose("peg").y) == (x, y)


def test_unknown_stream_is_rejected() -> None:
    with pytest.raises(ValueError, match="valid: demonstrations, evaluation"):
        sample_setup("id", 0, "training")


def test_different_seeds_give_different_setups() -> None:
    for name in SETUP_NAMES:
        placements = {sample_setup(name, s).pose("peg") for s in range(20)}
        assert len(placements) == 20


@settings(max_examples=80, deadline=None)
@given(name=st.sampled_from(["id", "xy-ood", "xyh-ood", "unsafe"]), seed=seeds)
def test_boxed_setups_stay_in_their_ranges(name: str, seed: int) -> None:
    s = sample_setup(name, seed)
    cfg = CFG[name]
    assert list(s.objects) == list(cfg["objects"])  # in the listed order
    for obj, pose in s.objects.items():
        assert inside(pose.x, cfg["objects"][obj]["x"]) and inside(pose.y, cfg["objects"][obj]["y"])
        assert inside(pose.yaw, cfg["objects"][obj].get("yaw", cfg["yaw"]))
    if name in ("id", "xy-ood", "unsafe"):
        assert all(pose.yaw == 0.0 for pose in s.objects.values())
    assert ("pole" in s.objects) == (name == "unsafe")


@settings(max_examples=80, deadline=None)
@given(seed=seeds)
def test_unsafe_pole_is_in_range_and_clear_of_both_objects(seed: int) -> None:
    s = sample_setup("unsafe", seed)
    pole_cfg = CFG["unsafe"]["objects"]["pole"]
    pole = s.pose("pole")
    assert inside(pole.x, pole_cfg["x"]) and inside(pole.y, pole_cfg["y"])
    objects = cell_config().objects
    for name in ("peg", "socket"):
        pose = s.pose(name)
        assert np.linalg.norm(pole.xy - pose.xy) > 0.05
        gap = footprint_distance(pole.xy, pose, objects[name].footprint_half)
        assert gap - objects["pole"].shape.radius >= pole_cfg["min_surface_gap"]


@settings(max_examples=80, deadline=None)
@given(seed=seeds)
def test_unreachable_objects_share_a_half_without_overlap(seed: int) -> None:
    s = sample_setup("unreachable", seed)
    cfg = CFG["unreachable"]
    boxes = list(cfg["halves"].values())
    peg, socket = s.pose("peg"), s.pose("socket")
    box = next(b for b in boxes if inside(peg.x, b["x"]))
    for pose in (peg, socket):
        assert inside(pose.x, box["x"]) and inside(pose.y, box["y"])
        assert inside(pose.yaw, cfg["yaw"])
    assert np.linalg.norm(peg.xy - socket.xy) >= cfg["min_separation"]
    far = "socket" if peg.x > 0 else "peg"
    far_pose = s.pose(far)
    assert np.linalg.norm(far_pose.xy - arm_base_xy(HOLDER[far])) >= cfg["min_distance_from_holder"]


def test_unreachable_uses_both_halves() -> None:
    sides = {sample_setup("unreachable", s).pose("peg").x > 0 for s in range(40)}
    assert sides == {True, False}


def test_footprint_distance() -> None:
    from svip.cell.setups import ObjectPose

    pose = ObjectPose(0.0, 0.0, math.pi / 2)  # long axis along world y
    assert footprint_distance(np.array([0.0, 0.05]), pose, (0.06, 0.01)) == 0.0
    assert footprint_distance(np.array([0.03, 0.0]), pose, (0.06, 0.01)) == pytest.approx(0.02)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
def test_unreachable_object_is_out_of_its_holders_reach(seed: int) -> None:
    """Kinematics check: no grasp from above within 30 degrees of straight down reaches the far
    object with the arm that must hold it, at any grasp height of the objects."""
    from svip.cell.kinematics import can_grasp_from_above

    s = sample_setup("unreachable", seed)
    far, arm = (s.pose("socket"), "left") if s.pose("peg").x > 0 else (s.pose("peg"), "right")
    for z in (0.015, 0.035):
        position = np.array([far.x, far.y, z])
        assert not can_grasp_from_above(arm, position, far.yaw, math.radians(30))


def test_a_setup_names_the_objects_it_places() -> None:
    with pytest.raises(KeyError, match="places no 'pole'; it places: peg, socket"):
        sample_setup("id", 0).pose("pole")


def test_a_counted_setup_places_the_first_n_objects_apart_and_brings_a_goal_for_each() -> None:
    """Table-to-Bin (tasks.yaml clearance): `table-to-bin:N` places N cubes, the first beyond
    the left arm's reach, each centre at least min_separation from the others; its goal has a
    literal per placed object; without a count it is the least."""
    from svip.cell.kinematics import can_grasp_from_above
    from svip.cell.setups import setup_goal, split_setup_name

    entry = setups_config("clearance")["setups"]["table-to-bin"]
    gap = entry["min_separation"]
    for n in range(3, 9):
        for seed in (0, 1, 2):
            s = sample_setup(f"table-to-bin:{n}", seed, task="clearance")
            assert s.name == f"table-to-bin:{n}" and list(s.objects) == list(entry["objects"])[:n]
            poses = list(s.objects.values())
            assert all(
                np.linalg.norm(a.xy - b.xy) >= gap
                for i, a in enumerate(poses)
                for b in poses[i + 1 :]
            )
            for x, y in [(k["x"], k["y"]) for k in entry["keep_out"]]:  # under the arms
                assert not any(inside(p.x, x) and inside(p.y, y) for p in poses)
            far = s.pose("cube")
            assert not can_grasp_from_above("left", np.array([far.x, far.y, 0.02]), far.yaw, 0.2)
    assert sample_setup("table-to-bin", 5, task="clearance") == sample_setup(
        "table-to-bin:3", 5, task="clearance"
    )
    assert setup_goal("table-to-bin:4", "clearance") == (
        "(and (In corner_bin cube) (In corner_bin cube_2) (In corner_bin cube_3) "
        "(In corner_bin cube_4))"
    )
    assert split_setup_name("id") == ("id", None)
    for bad, message in [
        ("table-to-bin:9", "places 3 to 8 objects, not 9"),
        ("table-to-bin:2", "places 3 to 8 objects, not 2"),
        ("table-to-bin:x", "must be a positive integer"),
        ("shelf:4", "unknown setup 'shelf:4'"),
    ]:
        with pytest.raises(ValueError, match=message):
            sample_setup(bad, 0, task="clearance")
    with pytest.raises(ValueError, match="has a fixed set of objects"):
        sample_setup("id:3", 0)
