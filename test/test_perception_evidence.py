"""Evidence across frames (svip.perception.evidence): an object missed in a frame keeps its last
measurement for a while; a still, resting object is measured by the median of its frames."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from svip.perception.clouds import Perception
from svip.perception.evidence import EvidenceParams, ObjectEvidence, axis_median
from svip.perception.models import ObjectModel

PEG = {"peg": ObjectModel((0.06, 0.01, 0.01))}


def _seen(
    stamp: float,
    peg: tuple[float, float, float] | None,
    yaw: float = 0.3,
    held=False,
    half=(0.06, 0.01, 0.01),
):
    """A frame with the peg resting on the table (z = 0) at `peg`, or held above it, or missed."""
    seen = Perception(np.zeros((0, 3)), np.zeros(0, np.uint8), table_height=0.0, stamp=stamp)
    if peg is None:
        seen.object_centres["peg"] = None
        seen.object_clouds["peg"] = np.zeros((0, 3))
        seen.object_yaw["peg"] = seen.object_half_extents["peg"] = None
        return seen
    centre = np.array([*peg[:2], 0.01 + (0.1 if held else 0.0)])
    seen.object_centres["peg"] = centre
    seen.object_clouds["peg"] = centre + np.zeros((10, 3))
    seen.object_yaw["peg"] = yaw
    seen.object_half_extents["peg"] = np.array(half)
    seen.object_occlusion["peg"] = 0.0
    return seen


def test_a_missed_object_keeps_its_last_measurement_for_max_age() -> None:
    evidence = ObjectEvidence(EvidenceParams(max_age_s=0.3))
    evidence.update(_seen(0.0, (0.1, 0.5, 0.0)))
    assert evidence.missing(_seen(0.1, None)) == {"peg"}
    filled = evidence.update(_seen(0.2, None))
    np.testing.assert_allclose(filled.object_centres["peg"], [0.1, 0.5, 0.01])
    assert len(filled.object_clouds["peg"]) == 10
    assert evidence.update(_seen(0.5, None)).object_centres["peg"] is None  # too old


def test_a_still_resting_object_is_the_median_of_its_frames() -> None:
    evidence = ObjectEvidence(EvidenceParams(frames=5, still_m=0.01))
    xs = [0.100, 0.104, 0.097, 0.101, 0.130]  # the last one moved: a new rest
    yaws = [0.30, 0.33, 0.28 + math.pi, 0.31]  # axes modulo pi
    out = None
    for k, (x, yaw) in enumerate(zip(xs[:4], yaws, strict=True)):
        out = evidence.update(_seen(0.1 * k, (x, 0.5, 0.0), yaw))
    assert out.object_centres["peg"][0] == pytest.approx(np.median(xs[:4]))
    assert out.object_yaw["peg"] == pytest.approx(0.305)
    # the cloud moves with the fused centre
    np.testing.assert_allclose(out.object_clouds["peg"].mean(axis=0), out.object_centres["peg"])
    moved = evidence.update(_seen(0.4, (xs[4], 0.5, 0.0)))
    assert moved.object_centres["peg"][0] == pytest.approx(0.130)


def test_a_held_object_is_not_fused() -> None:
    evidence = ObjectEvidence(EvidenceParams())
    evidence.update(_seen(0.0, (0.100, 0.5, 0.0), held=True))
    out = evidence.update(_seen(0.1, (0.105, 0.5, 0.0), held=True))
    assert out.object_centres["peg"][0] == pytest.approx(0.105)


def test_axis_median_wraps_modulo_pi() -> None:
    assert axis_median([math.pi / 2 - 0.01, -math.pi / 2 + 0.03], 1.5) == pytest.approx(
        -math.pi / 2 + 0.01
    )


def test_bad_evidence_settings_are_named() -> None:
    with pytest.raises(ValueError, match=r"unknown keys \['frame'\]"):
        EvidenceParams.from_mapping({"frame": 3})
    with pytest.raises(ValueError, match="frames and first_frames must be >= 1"):
        EvidenceParams.from_mapping({"frames": 0})
    with pytest.raises(ValueError, match="footprint_tolerance and footprint_floor_m"):
        EvidenceParams.from_mapping({"footprint_tolerance": 0.0})


def _gripper(x: float, y: float, z: float, yaw: float = 0.0) -> SimpleNamespace:
    c, s = math.cos(yaw), math.sin(yaw)
    return SimpleNamespace(
        position=np.array([x, y, z]), rotation=np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    )


def test_a_carried_object_measured_badly_is_where_its_gripper_carried_it() -> None:
    """A held peg's mask eroded to a stub (a box 2 cm long where the model says 12): the
    last good measurement moved as the gripper moved, by forward kinematics, stands in."""
    evidence = ObjectEvidence(EvidenceParams(carry_max_age_s=2.0), PEG)
    grip = {"right": _gripper(0.1, 0.57, 0.11)}  # 7 cm from the peg's centre: it carries it
    evidence.update(_seen(0.0, (0.1, 0.5, 0.0), yaw=0.0, held=True), grip)
    # the gripper moved 3 cm along x and turned a quarter turn about its own vertical axis
    moved = {"right": _gripper(0.13, 0.57, 0.11, math.pi / 2)}
    stub = _seen(0.9, (0.2, 0.2, 0.0), held=True, half=(0.01, 0.01, 0.01))
    out = evidence.update(stub, moved)
    # the peg turned about the gripper: from 7 cm in -y of it to 7 cm in +x of it
    np.testing.assert_allclose(out.object_centres["peg"], [0.20, 0.57, 0.11], atol=1e-9)
    assert abs(out.object_yaw["peg"]) == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(out.object_clouds["peg"].mean(axis=0), [0.20, 0.57, 0.11])
    np.testing.assert_allclose(out.object_half_extents["peg"], [0.06, 0.01, 0.01])
    assert evidence.rejected == {"peg": 1}
    # a good measurement is taken as it is, and carried from there
    good = evidence.update(_seen(1.0, (0.21, 0.57, 0.0), held=True), moved)
    assert good.object_centres["peg"][0] == pytest.approx(0.21)
    # past carry_max_age_s nothing stands in: the bad measurement stands
    late = evidence.update(_seen(3.5, (0.3, 0.3, 0.0), held=True, half=(0.01, 0.01, 0.01)), moved)
    assert late.object_centres["peg"][0] == pytest.approx(0.3)


def test_a_gripper_over_a_resting_object_does_not_carry_it() -> None:
    """A gripper hovering 9 cm over a peg on the table (about to pick it) carries nothing: a
    bad measurement after it went down and up again is not its stand-in moved with it."""
    evidence = ObjectEvidence(EvidenceParams(max_age_s=0.5, carry_max_age_s=2.0), PEG)
    over = {"right": _gripper(0.1, 0.5, 0.1)}
    evidence.update(_seen(0.0, (0.1, 0.5, 0.0)), over)  # resting under the gripper
    lifted = {"right": _gripper(0.1, 0.5, 0.1)}  # down, closed, up: the same pose again
    stub = _seen(1.0, (0.1, 0.5, 0.0), held=True, half=(0.01, 0.01, 0.01))
    out = evidence.update(stub, lifted)
    assert out.object_centres["peg"][2] == pytest.approx(0.11)  # the measurement stands
    assert evidence.rejected == {}


def test_an_object_nothing_carries_measured_badly_keeps_its_last_good_measurement() -> None:
    evidence = ObjectEvidence(EvidenceParams(max_age_s=0.3), PEG)
    far = {"left": _gripper(0.5, 0.0, 0.3)}  # no gripper near the peg
    evidence.update(_seen(0.0, (0.1, 0.5, 0.0), held=True), far)
    # a box a quarter too long is still the peg; one half as long is not
    ok = evidence.update(_seen(0.1, (0.11, 0.5, 0.0), held=True, half=(0.07, 0.012, 0.01)), far)
    assert ok.object_centres["peg"][0] == pytest.approx(0.11)
    bad = evidence.update(_seen(0.2, (0.2, 0.5, 0.0), held=True, half=(0.03, 0.01, 0.01)), far)
    assert bad.object_centres["peg"][0] == pytest.approx(0.11)
    # too old to stand in: the measurement stands (an object never vanishes)
    alone = evidence.update(_seen(0.5, (0.2, 0.5, 0.0), held=True, half=(0.03, 0.01, 0.01)), far)
    assert alone.object_centres["peg"][0] == pytest.approx(0.2)
    assert evidence.rejected == {"peg": 1}


def test_objects_without_a_model_are_never_replaced() -> None:
    evidence = ObjectEvidence(EvidenceParams())  # no models
    evidence.update(_seen(0.0, (0.1, 0.5, 0.0), held=True))
    out = evidence.update(_seen(0.1, (0.2, 0.5, 0.0), held=True, half=(0.01, 0.01, 0.01)))
    assert out.object_centres["peg"][0] == pytest.approx(0.2) and not evidence.rejected


def test_a_lifted_object_measured_badly_is_not_stood_in_for_by_its_rest() -> None:
    """The peg just picked: its mask cut to a stub by the closed fingers (a box 6 cm long
    where the model says 12), 8 cm up, 0.1 s after its last good resting frame. Its resting
    median would say it is still on the table (the pick's check then failed a pick that had
    lifted it): the measurement stands, and is the peg's evidence from then on."""
    evidence = ObjectEvidence(EvidenceParams(max_age_s=0.5, still_m=0.01), PEG)
    grip = {"right": _gripper(0.1, 0.5, 0.02)}
    for k in range(5):
        evidence.update(_seen(0.1 * k, (0.1, 0.5, 0.0)), grip)
    up = {"right": _gripper(0.1, 0.5, 0.1)}
    stub = _seen(0.5, (0.1, 0.5, 0.0), held=True, half=(0.03, 0.01, 0.01))
    out = evidence.update(stub, up)
    assert out.object_centres["peg"][2] == pytest.approx(0.11)
    assert float(np.median(out.object_clouds["peg"][:, 2])) == pytest.approx(0.11)
    assert evidence.rejected == {}
    # the next stub is carried from it by the gripper, not dropped back onto the table
    again = evidence.update(_seen(0.6, (0.3, 0.3, 0.0), held=True, half=(0.03, 0.01, 0.01)), up)
    assert again.object_centres["peg"][2] == pytest.approx(0.11)
    assert again.object_centres["peg"][0] == pytest.approx(0.1)


def test_a_resting_object_measured_badly_keeps_its_rest() -> None:
    """A resting peg whose mask eroded to a stub (its points still on its top face) is its
    resting median: only points above its rest say it left it."""
    evidence = ObjectEvidence(EvidenceParams(max_age_s=0.5, still_m=0.01), PEG)
    for k in range(5):
        evidence.update(_seen(0.1 * k, (0.1, 0.5, 0.0)))
    out = evidence.update(_seen(0.5, (0.13, 0.5, 0.0), half=(0.03, 0.01, 0.01)))
    assert out.object_centres["peg"][0] == pytest.approx(0.1)
    assert evidence.rejected == {"peg": 1}


def _at(
    stamp: float, z: float, half_z: float, along: float = 0.03, spread: float = 0.0
) -> Perception:
    """The peg's measurement with its cloud from height z up by `spread` and a box stood on
    the table (as perception stands one whose lowest point is near it): bottom at 0, half
    height half_z."""
    seen = _seen(stamp, (0.1, 0.5, 0.0), half=(along, 0.01, half_z))
    seen.object_centres["peg"] = np.array([0.1, 0.5, half_z])
    cloud = np.tile([0.1, 0.5, 0.0], (10, 1))
    cloud[:, 2] = np.linspace(z, z + spread, 10)
    seen.object_clouds["peg"] = cloud
    return seen


def test_a_measurement_higher_than_a_stand_in_of_the_lift_itself_stands() -> None:
    """The socket halfway up in one frame (its box stood on the table: it counts as resting)
    and higher in the next, both cut short by the fingers: the second is not stood in for by
    the first, though it lies below the first's highest points, a mask bled onto the fingers
    (dev seed 7001: the pick read 2 cm of rise, 'still on the table')."""
    evidence = ObjectEvidence(EvidenceParams(max_age_s=0.5, still_m=0.01), PEG)
    for k in range(5):
        evidence.update(_seen(0.1 * k, (0.1, 0.5, 0.0)))
    # its mask bled up onto the fingers: points up to 11 cm above its lowest
    half_up = evidence.update(_at(0.5, 0.05, 0.08, spread=0.11))
    assert half_up.object_clouds["peg"][0, 2] == pytest.approx(0.05)
    up = evidence.update(_at(0.6, 0.1, 0.1))
    assert up.object_clouds["peg"][0, 2] == pytest.approx(0.1)
    # the same height again, cut short: the frame of 0.6 s stands in for it
    again = evidence.update(_at(0.7, 0.104, 0.1, along=0.01))
    assert again.object_clouds["peg"][0, 2] == pytest.approx(0.1)
    assert evidence.rejected == {"peg": 1}


def test_the_objects_stood_in_for_or_measured_as_they_cannot_be_are_unmeasured() -> None:
    # The executive cannot tell a stand-in from a measurement by its values: a held socket's
    # resting stand-in, or a fragment of its mask on the table, read as the socket dropped
    # (xy-ood 730015). Perception names them.
    evidence = ObjectEvidence(EvidenceParams(max_age_s=0.3), PEG)
    first = evidence.update(_seen(0.0, (0.1, 0.5, 0.0)))
    assert first.unmeasured == frozenset()
    assert evidence.update(_seen(0.1, None)).unmeasured == {"peg"}  # missed: stood in for
    stub = _seen(0.2, (0.1, 0.5, 0.0), half=(0.015, 0.01, 0.01))  # cannot be the peg
    out = evidence.update(stub)
    assert out.unmeasured == {"peg"}
    np.testing.assert_allclose(out.object_centres["peg"], [0.1, 0.5, 0.01])  # its rest
    assert evidence.update(_seen(0.3, (0.1, 0.5, 0.0))).unmeasured == frozenset()
    # nothing to stand in (the last good measurement too old): the stub stands, unmeasured
    late = evidence.update(_seen(2.0, (0.2, 0.5, 0.0), half=(0.015, 0.01, 0.01)))
    np.testing.assert_allclose(late.object_centres["peg"], [0.2, 0.5, 0.01])
    assert late.object_half_extents["peg"][0] == pytest.approx(0.015)
    assert late.unmeasured == {"peg"}
