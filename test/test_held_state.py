"""The held account on disk (svip.scene_graph.held_state): a fresh account restored from the
file goes on holding what the saved one held, in the episode it was saved in only; a corrupt,
truncated or foreign file is refused naming the file; the account's revision moves when what a
restart needs changes (a grasp fixed or ended, a gripper near a resting object), not with every
observation."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_held_account import REST, Stream, picked

from svip.files import FileError
from svip.scene_graph.held_state import FILE_NAME, HeldAccountFile, unusable
from svip.scene_graph.poses import make_pose


def test_a_restored_account_goes_on_holding_at_the_saved_grasp(tmp_path) -> None:
    stream = Stream()
    grasp, poses = picked(stream)
    saved = HeldAccountFile(tmp_path)
    saved.write(stream.account.state(), "ep-1")
    assert (tmp_path / FILE_NAME).is_file()

    read = saved.read()
    assert read is not None and read.episode == "ep-1" and unusable(read, "ep-1") == ""
    restarted = Stream()
    restarted.t = stream.t
    # without the saved account the held peg, hidden by the fingers, has no account
    assert Stream().step(grasp, None, held=True) == {}
    restarted.account.restore(read.state)
    again = restarted.step(grasp, None, held=True)
    assert np.allclose(again["peg"], poses["peg"], atol=1e-12)
    # and the grasp stands without the AtGrasp edge while the gripper stays closed, as before
    assert np.allclose(restarted.step(grasp, None, resting=False)["peg"], poses["peg"])
    assert restarted.account.grasps()["peg"][0] == "left"
    assert restarted.step(grasp, None, resting=False, opening=0.95) == {}


def test_the_resting_views_before_a_pick_are_carried_over(tmp_path) -> None:
    """Killed while the gripper hovers over the peg: the restarted account fixes the grasp
    from the views its predecessor saw (the peg was clear of the gripper in none since)."""
    stream = Stream()
    far = make_pose(REST + np.array([0.0, 0.0, 0.3]), np.array([0.0, 1.0, 0.0, 0.0]))
    for _ in range(5):
        stream.step(far, REST)
    near = make_pose(REST + np.array([0.0, 0.0, 0.02]), np.array([0.0, 1.0, 0.0, 0.0]))
    before = stream.account.revision
    stream.step(near, REST)
    assert stream.account.revision == before + 1  # the views now wait for the pick
    HeldAccountFile(tmp_path).write(stream.account.state(), "ep")
    restarted = Stream()
    restarted.t = stream.t
    restarted.account.restore(HeldAccountFile(tmp_path).read().state)
    assert "peg" in restarted.step(near, None, held=True)
    fresh = Stream()
    fresh.t = stream.t
    assert fresh.step(near, None, held=True) == {}
    assert "not seen resting" in fresh.account.why["peg"]


def test_the_revision_moves_with_what_a_restart_needs_only() -> None:
    stream = Stream()
    far = make_pose(REST + np.array([0.0, 0.0, 0.3]), np.array([0.0, 1.0, 0.0, 0.0]))
    start = stream.account.revision
    for _ in range(8):  # resting views come and go: nothing a restart needs changed
        stream.step(far, REST)
    assert stream.account.revision == start
    grasp, _ = picked(stream)
    picked_at = stream.account.revision
    assert picked_at > start
    for _ in range(5):  # held, nothing changes
        stream.step(grasp, None, held=True)
    assert stream.account.revision == picked_at
    stream.step(grasp, None, resting=False, opening=0.95)  # let go
    assert stream.account.revision == picked_at + 1
    stream.account.reset()
    assert stream.account.revision == picked_at + 2


def test_another_episodes_account_is_not_restored(tmp_path) -> None:
    stream = Stream()
    picked(stream)
    HeldAccountFile(tmp_path).write(stream.account.state(), "0123456789abcdef")
    read = HeldAccountFile(tmp_path).read()
    why = unusable(read, "fedcba9876543210")
    assert why == "it is of episode 01234567, the cell runs fedcba98"


def test_no_file_is_no_account(tmp_path) -> None:
    assert HeldAccountFile(tmp_path / "absent").read() is None


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ('{"format": "svip-held-account/1", "episode": "e", ', "truncated"),
        ("\xff\xfe", "not text"),
        ('{"format": "svip-bridge-state/1"}', "not a held account"),
        ("[1, 2]", "not a held account"),
        ('{"format": "svip-held-account/1", "episode": "e"}', "without"),
    ],
)
def test_a_corrupt_or_foreign_file_is_refused_naming_it(tmp_path, text, says) -> None:
    path = tmp_path / FILE_NAME
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(FileError) as caught:
        HeldAccountFile(tmp_path).read()
    assert str(path) in str(caught.value) and says in str(caught.value)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("grasp", [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]),  # six numbers
        ("grasp", [0.0, 0.0, float("nan"), 1.0, 0.0, 0.0, 0.0]),
        ("grasp", [0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0]),  # not a unit quaternion
        ("half", "wide"),
        ("arm", 3),
    ],
)
def test_a_bad_value_is_refused_naming_the_file(tmp_path, field, value) -> None:
    stream = Stream()
    picked(stream)
    saved = HeldAccountFile(tmp_path)
    saved.write(stream.account.state(), "e")
    doc = json.loads(saved.path.read_text())
    doc["grasps"]["peg"][field] = value
    saved.path.write_text(json.dumps(doc))
    with pytest.raises(FileError, match="bad value") as caught:
        saved.read()
    assert str(saved.path) in str(caught.value)
