"""Evidence across frames (svip.perception.evidence): an object missed in a frame keeps its last
measurement for a while; a still, resting object is measured by the median of its frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from svip.perception.clouds import Perception
from svip.perception.evidence import EvidenceParams, ObjectEvidence, axis_median


def _seen(stamp: float, peg: tuple[float, float, float] | None, yaw: float = 0.3, held=False):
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
    seen.object_half_extents["peg"] = np.array([0.06, 0.01, 0.01])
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
