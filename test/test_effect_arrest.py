"""The held insertion's arrest (svip.skills.effects.EffectWatch with effects.yaml's `arrest`):
a peg jammed at the socket's mouth, read where it stopped, is not a done insertion, while one
stopped at the pin is. The readings are the robot's held account (the peg's `along` in the
socket's frame, mm, one per camera frame) as recorded in trials of the learned insertion,
realistic profile; the simulator's truth beside them (in the comments) was read by an analysis
script, never by the watch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from svip.config import load_yaml
from svip.scene_graph.graph import CONTACT, Edge, GraphNode, SceneGraph
from svip.scene_graph.poses import make_pose, yaw_quat
from svip.skills.effects import (
    HELD,
    EffectSettings,
    EffectWatch,
    GraspWatchReset,
    load_effect_settings,
    load_effects,
)
from svip.skills.registry import find_skills

# held-out 720004 (id): the peg stopped at the mouth (truth 119.9-118.2 mm from 121.0 on,
# reward 3, the pin at 100.3) and the fingers slid 19 mm along it as the policy pushed on
JAMMED = (145.0, 138.1, 131.3, 124.3, 121.0, 119.5, 116.3, 112.6, 105.9, 103.0, 101.6, 101.0)
# held-out 720040 (xyh-ood): jammed (truth 119.2-117.3), pulled out 20 mm by the policy and
# pushed in again, jammed again (truth 118.4, 117.9), the account 16.5 mm deep since the slide
JAMMED_TWICE = (
    *(154.1, 147.7, 141.1, 134.5, 127.3, 120.4, 118.8, 116.6, 111.2, 108.3, 104.0, 102.3),
    *(122.8, 122.2, 122.3, 116.2, 110.1, 104.8, 102.0, 100.9),
)
# development seed 7000 (xyh-ood): at the pin from 100.7 on (truth 100.1-100.4, reward 4); the
# fingers then slide along the stopped peg
AT_THE_PIN = (135.4, 127.4, 120.3, 112.8, 105.6, 100.7, 98.8, 98.4, 97.9, 97.5)
# held-out 720049 (xy-ood): coming in at 4-7 mm a frame with the account 7.5 mm deep of the
# truth (the last frame: truth 101.0, reward 2, the pin not touched yet)
COMING_IN = (140.6, 132.2, 125.1, 117.8, 110.5, 103.4, 97.2, 93.5)
# development seed 7025 (xyh-ood) through the node graph: the monitor's observations with
# fresh perception, (the cell's time s, the account's along mm), the frames landing late on
# the joint states; the truth came in at 60-80 mm/s without stopping and was at the pin from
# 13.04 s on (100.3-100.5 mm, reward 4)
LATE_FRAMES = (
    *((12.50, 136.4), (12.56, 132.3), (12.68, 123.6), (12.70, 122.2), (12.80, 115.0)),
    *((12.90, 107.6), (13.00, 101.3), (13.04, 101.5), (13.14, 101.3), (13.24, 100.7)),
    *((13.34, 98.9), (13.44, 97.1)),
)


@pytest.fixture(scope="module")
def effect():
    effect = load_effects([find_skills().get("insert").path])["insert"]
    assert effect.poses == HELD
    return effect


@pytest.fixture(scope="module")
def settings() -> EffectSettings:
    settings = load_effect_settings()
    assert settings.arrest is not None
    return settings


# the monitor's graph of the two in contact (a held effect's pose is the account's, not its)
GRAPH = SceneGraph(
    tuple(GraphNode(n, "object") for n in ("peg", "socket")), (Edge("peg", "socket", CONTACT),)
)
SOCKET_YAW = -0.7  # the left arm holds the socket turned so, 20 cm above the table
SOCKET = make_pose(np.array([-0.02, 0.5, 0.2]), yaw_quat(SOCKET_YAW))


def held(along_mm: float) -> dict[str, np.ndarray]:
    """The account's poses with the peg `along_mm` along the socket's axis (and 2 mm across,
    as recorded), turned a half turn as the right arm holds it."""
    c, s = math.cos(SOCKET_YAW), math.sin(SOCKET_YAW)
    offset = np.array([c * along_mm - s * 2.0, s * along_mm + c * 2.0, 0.0]) / 1000
    return {"socket": SOCKET, "peg": make_pose(SOCKET[:3] + offset, yaw_quat(SOCKET_YAW + math.pi))}


def watched(effect, settings, readings, arrest=True) -> tuple[EffectWatch, int | None]:
    """The watch effects.yaml makes (or the same without its arrest) fed the readings in turn;
    the index of the frame it first said observed (None: never)."""
    watch = EffectWatch.from_settings(effect, settings)
    if not arrest:
        watch.arrest = None
    for k, along in enumerate(readings):
        if watch.update(GRAPH, held(along)):
            return watch, k
    return watch, None


def test_a_peg_jammed_at_the_mouth_is_not_done_where_the_sliding_fingers_read_it_in(
    effect, settings
):
    # without the arrest the slide's last readings (101-106 mm, still by still_m) are done
    assert watched(effect, settings, JAMMED, arrest=False)[1] is not None
    watch, seen = watched(effect, settings, JAMMED)
    assert seen is None and watch.jammed, watch.why
    assert "jammed" in watch.why
    assert watch.jam == pytest.approx(0.1195, abs=1e-4)  # where it stopped: 119.5 mm
    assert watch.slid_m == pytest.approx(0.1195 - 0.1010, abs=1e-4)
    # however long the fingers go on sliding and stand still there
    for _ in range(10):
        assert not watch.update(GRAPH, held(100.5))


def test_pulled_out_and_jammed_again_it_is_read_past_the_first_slide(effect, settings):
    assert watched(effect, settings, JAMMED_TWICE, arrest=False)[1] is not None
    watch, seen = watched(effect, settings, JAMMED_TWICE)
    assert seen is None and watch.jammed, watch.why
    # the second stop (100.9 mm by the account) read past the first slide (118.8 - 102.3 mm):
    # 117.4, where the truth was 117.9
    assert watch.slid_m == pytest.approx(0.1188 - 0.1023, abs=1e-4)
    assert watch.jam == pytest.approx(0.1174, abs=1e-4)


def test_pulled_out_after_a_jam_and_pushed_onto_the_pin_it_is_done(effect, settings):
    """A jam's slide is kept after it is pulled out: pushed in again to where the pin stops it
    (the account, 18.1 mm deep since the slide, reads 82 mm), the watch takes it as done there."""
    slid = 119.5 - 101.4
    again = (122.8, 115.0, 107.0, 99.0, 91.0, 84.0, 82.2, 82.0, 81.9, 81.8)
    watch, seen = watched(effect, settings, (*JAMMED[:-1], 101.4, *again))
    assert seen is not None and not watch.jammed, watch.why
    assert watch.slid_m == pytest.approx(slid / 1000, abs=1e-4)
    assert watch.arrested == pytest.approx((82.2 + slid) / 1000, abs=1e-4)


def test_a_peg_stopped_at_the_pin_is_done_once_it_stood(effect, settings):
    old, new = (watched(effect, settings, AT_THE_PIN, arrest=a)[1] for a in (False, True))
    assert old == 7 and new == 8  # one frame later: the stop (98.8 mm) counts from there
    watch, _ = watched(effect, settings, AT_THE_PIN)
    assert watch.arrested == pytest.approx(0.0988, abs=1e-4) and not watch.jammed


def test_a_peg_coming_in_is_not_done_before_it_stops(effect, settings):
    assert watched(effect, settings, COMING_IN, arrest=False)[1] is not None
    watch, seen = watched(effect, settings, COMING_IN)
    assert seen is None and "not seen to stop" in watch.why, watch.why
    # on the pin the next frame: it stops, and is done once it stood for the watch's frames
    watch, seen = watched(effect, settings, (*COMING_IN, 92.4, 92.1, 91.9, 91.8))
    assert seen == len(COMING_IN) + 2 and not watch.jammed, watch.why


def test_a_pause_far_out_is_no_arrest_and_reset_forgets_the_jam(effect, settings):
    # standing at the skill's start, 8 cm out: beyond the window, not a stop at the socket
    watch, _ = watched(effect, settings, (182.0, 181.9, 181.9))
    assert watch.arrested is None
    watch, _ = watched(effect, settings, JAMMED)
    watch.reset()
    assert (watch.arrested, watch.jam, watch.slid_m) == (None, None, 0.0)


def test_a_re_pick_at_a_new_grasp_starts_the_monitors_watch_afresh(effect, settings):
    """The monitor's watch lives for the episode: a jam seen in one attempt must not hold the
    next attempt, made at a new grasp after a re-pick, back at the old stop (the executive's
    watch is made anew for each run of the skill)."""
    resets = GraspWatchReset()
    watch = EffectWatch.from_settings(effect, settings)
    watches = {"insert": watch}
    first = ("right", make_pose(np.array([0.0, 0.0, 0.03]), yaw_quat(0.0)))
    assert resets.update(watches, {"peg": first}) == ["insert"]  # the first pick
    for along in JAMMED:
        watch.update(GRAPH, held(along))
    assert watch.jammed
    assert resets.update(watches, {"peg": first}) == []  # the same grasp, frame after frame
    assert resets.update(watches, {}) == [] and watch.jammed  # released: what it saw stays
    again = ("right", make_pose(np.array([0.0, 0.0, 0.025]), yaw_quat(0.1)))
    assert resets.update(watches, {"peg": again}) == ["insert"]  # picked again
    assert not watch.jammed and watch.slid_m == 0.0
    seen = [watch.update(GRAPH, held(along)) for along in AT_THE_PIN]
    assert seen[-1], watch.why  # the new attempt read on its own: done at the pin


def test_observations_at_irregular_times_are_read_by_the_time_between_them(effect, settings):
    """The lengths per frame are taken times the frames' worth of time between observations:
    two 0.02 s apart (1.4 mm) are no stop. Read as one frame apart, the peg coming in was
    arrested at 122.2 mm, a jam 20 mm short, and never done."""
    old = EffectWatch.from_settings(effect, settings)
    assert not any(old.update(GRAPH, held(along)) for _, along in LATE_FRAMES)
    assert old.jammed and old.jam == pytest.approx(0.1222, abs=1e-4)
    watch, last, seen = EffectWatch.from_settings(effect, settings), None, None
    for k, (t, along) in enumerate(LATE_FRAMES):
        frames = 1.0 if last is None else (t - last) / 0.1
        last = t
        if watch.update(GRAPH, held(along), frames):
            seen = k
            break
    assert seen is not None and not watch.jammed, watch.why
    assert LATE_FRAMES[seen][0] >= 13.04  # not before the peg was at the pin
    assert watch.arrested == pytest.approx(0.1015, abs=1e-4)  # where it stopped: 101.5 mm


def test_bad_arrest_settings_are_named():
    raw = load_yaml("effects.yaml")
    for arrest, error in [
        ({**raw["arrest"], "jam_m": 0.03}, "0 < jam_m < window_m"),
        ({**raw["arrest"], "stop_m": 0.0}, "0 < stop_m"),
        ({**raw["arrest"], "release_m": -0.01}, "release_m must be > 0"),
        ({k: v for k, v in raw["arrest"].items() if k != "window_m"}, "arrest.window_m"),
    ]:
        with pytest.raises(ValueError, match=error):
            EffectSettings.from_dict(dict(raw, arrest=arrest))
