"""The executive's held record (svip.execution.held_record): what a restarted planner's
executive goes on from. Its file's form and refusals, and on the simulated cell (xyh-ood dev
seed 7001, realistic perception, where a planner killed mid-pick left its successor with no
plan): a pick under way when the record was written is held by the successor at the grasp the
verified pick fixed, from the joints and perception only; what the cell as now seen
contradicts is not restored."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from svip.action_layout import GRIPPER
from svip.cell.bridge import CellBridge
from svip.execution.cell import InProcessCell
from svip.execution.executive import Executive
from svip.execution.held import HeldObject
from svip.execution.held_record import (
    FILE_NAME,
    HeldRecord,
    HeldRecordFile,
    record_of,
    restore,
)
from svip.files import FileError
from svip.planning.scene import PerceivedObject
from svip.scene_graph.settings import load_scene_graph_config

SETUP, SEED = "xyh-ood", 7001  # the dev seed whose planner, killed mid-pick, found no plan
RELEASE = load_scene_graph_config().grasp.open_off


def model(name: str = "socket") -> PerceivedObject:
    cloud = np.array([[0.1, 0.5, 0.04], [0.12, 0.51, 0.045], [0.09, 0.49, 0.042]])
    return PerceivedObject(
        name, cloud, np.array([0.1, 0.5, 0.02]), 0.3, np.array([0.06, 0.02, 0.02]), 0.044
    )


def a_record() -> HeldRecord:
    grasp = np.eye(4)
    grasp[:3, 3] = [0.01, 0.0, 0.08]
    return HeldRecord(
        "e1", {"left": ("socket", HeldObject(grasp, model()))}, ("right", "peg", model("peg")),
        {"socket": 0.044}, 12.5,
    )  # fmt: skip


def test_the_record_comes_back_from_its_file_as_written(tmp_path) -> None:
    file = HeldRecordFile(tmp_path)
    assert file.read() is None  # none written: nothing to restore
    file.write(a_record())
    back = file.read()
    assert back.episode == "e1" and back.heights == {"socket": 0.044}
    obj, held = back.held["left"]
    assert obj == "socket" and np.allclose(held.grasp, a_record().held["left"][1].grasp)
    assert np.allclose(held.model.cloud, model().cloud) and held.model.height == 0.044
    assert back.picking[:2] == ("right", "peg")
    assert np.allclose(back.picking[2].centre, model("peg").centre)


@pytest.mark.parametrize(
    ("change", "said"),
    [
        (lambda d: d.pop("episode"), "without \\['episode'\\]"),
        (lambda d: d.update(format="svip-held-account/1"), "not an executive's held record"),
        (lambda d: d["held"]["left"].update(grasp=[0.0] * 15), "grasp: expected 16"),
        (lambda d: d["held"]["left"]["model"].update(cloud=[]), "cloud"),
        (lambda d: d["picking"].update(arm="middle"), "arm: expected one of"),
        (lambda d: d["held"]["left"]["model"].update(yaw=float("nan")), "yaw"),
    ],
)
def test_a_bad_record_file_names_the_file_and_what_is_wrong(tmp_path, change, said) -> None:
    file = HeldRecordFile(tmp_path)
    file.write(a_record())
    doc = json.loads(file.path.read_text())
    change(doc)
    file.path.write_text(json.dumps(doc))
    with pytest.raises(FileError, match=said) as caught:
        file.read()
    assert FILE_NAME in str(caught.value)


def test_a_truncated_record_file_is_refused(tmp_path) -> None:
    file = HeldRecordFile(tmp_path)
    file.write(a_record())
    file.path.write_text(file.path.read_text()[:40])
    with pytest.raises(FileError, match="truncated"):
        file.read()


@pytest.fixture(scope="module")
def planner():
    from svip.planning.assembly import PlannerSources, build_planner, planner_effects

    planner = build_planner(PlannerSources())
    return planner, planner_effects(planner)


def test_a_pick_under_way_is_held_by_the_successor_at_the_verified_grasp(planner) -> None:
    planner, effects = planner
    bridge = CellBridge(SETUP, SEED, on_limit="clip")
    try:
        profile = bridge.perception.profile("realistic")
        cell = InProcessCell(bridge, profile=profile, seed=SEED, expected=("peg", "socket"))
        first = Executive(planner, cell, {}, effects=effects)
        result = planner.plan(first.observe(), "(DoneBiOp insert)", 60.0, seed=SEED)
        assert result.plan is not None, result.reason
        steps = iter(result.plan.steps)
        for step in steps:
            if step.action == "pick":
                break
            first.execute(step, SEED)
        arm, obj = step.arm, step.arguments["?o"]
        # written at the pick's start; the executive that wrote it dies, the pick runs on
        record = record_of(first, "e1", (arm, obj))
        assert record.picking is not None and not record.held
        before = cell.observe()[0]  # the cell as seen just before the pick (the object resting)
        first.execute(step, SEED)
        assert first.holding.holding(arm) == obj  # the pick verified by its own executive
        verified = first.holding.held[arm][1].grasp

        scene, _ = cell.observe()  # what the successor sees: the cell's own sense, now
        successor = Executive(planner, cell, {}, effects=effects)
        said = restore(successor, record, scene, RELEASE)
        assert successor.holding.holding(arm) == obj, said
        restored = successor.holding.held[arm][1].grasp
        assert np.linalg.norm(restored[:3, 3] - verified[:3, 3]) < 0.005, said
        assert np.allclose(restored[:3, :3], verified[:3, :3], atol=0.02), said
        # the successor's scene puts the object where the verified account does
        ours, theirs = successor.observe().objects[obj], first.observe().objects[obj]
        assert np.linalg.norm(ours.centre - theirs.centre) < 0.005
        assert np.allclose(ours.half_extents, theirs.half_extents, atol=0.002)

        # what the cell as seen contradicts is not restored
        held = record_of(first, "e1", None)
        assert held.held and held.picking is None
        opened = scene.q.copy()
        opened[GRIPPER[arm]] = 1.0
        fresh = Executive(planner, cell, {}, effects=effects)
        said = restore(fresh, held, replace(scene, q=opened), RELEASE)
        assert fresh.holding.holding(arm) is None and "is open" in said[0]
        closed = scene.q.copy()
        closed[GRIPPER[arm]] = 0.0  # the fingers met: closed on nothing
        fresh = Executive(planner, cell, {}, effects=effects)
        said = restore(fresh, record, replace(scene, q=closed), RELEASE)
        assert fresh.holding.holding(arm) is None and "did not take" in said[0]
        grasping = before.q.copy()
        grasping[GRIPPER[arm]] = scene.q[GRIPPER[arm]]  # closed on it, but it still rests
        fresh = Executive(planner, cell, {}, effects=effects)
        said = restore(fresh, record, replace(before, q=grasping), RELEASE)
        assert fresh.holding.holding(arm) is None and "still seen on the table" in said[0]
    finally:
        bridge.close()
