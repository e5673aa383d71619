"""`svip segment` and `svip graph` on freshly recorded demonstrations, run as a user would (the
checks of their errors through svip's main in this process: conftest.svip_main)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import svip_main
from pddl.parser.domain import DomainParser
from recorded_demos import record_demos, run_svip

from svip.planning.demonstration_models import pose7_to_matrix
from svip.planning.skill_grasps import GraspTolerance, SkillGrasps
from svip.scene_graph.dataset import SkillDataset
from svip.skills.pddl import parse_streams

pytestmark = pytest.mark.slow

SKELETON = ["transit", "pick", "transfer", "transit", "pick", "transfer", "insert"]


def svip(*args: str) -> subprocess.CompletedProcess:
    return run_svip(*args, timeout=300)


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> Path:
    return record_demos(tmp_path_factory.getbasetemp(), 2)


@pytest.fixture(scope="module")
def noisy(tmp_path_factory) -> Path:
    return record_demos(tmp_path_factory.getbasetemp(), 2, noise=True)


def damaged(bag: Path, where: Path, how: str) -> Path:
    """A copy of `bag` whose mcap file is cut in half ('truncated') or zeroed in the middle."""
    copy = where / f"{bag.name}_{how}"
    shutil.copytree(bag, copy)
    mcap = next(copy.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    if how == "truncated":
        del data[len(data) // 2 :]
    else:
        middle = len(data) // 2
        data[middle : middle + 4096] = bytes(4096)
    mcap.write_bytes(bytes(data))
    return copy


def test_segment_prints_the_skeleton_and_writes_pddl_and_the_dataset(clean, tmp_path) -> None:
    bags = [clean / "episode_0000", clean / "episode_0001"]
    out, report = tmp_path / "skills", tmp_path / "skeletons.json"
    result = svip("segment", *map(str, bags), "--out", str(out), "--json", str(report))
    assert result.returncode == 0, result.stdout + result.stderr
    text = result.stdout
    for bag in bags:
        assert f"== {bag}" in text and f"{bag.name}: 7 operations:" in text
    assert "2 demonstrations segmented, 0 failed; 1 distinct skeleton(s)" in text
    assert f"2 x {' '.join(SKELETON)} (7 operations)" in text
    assert "AtGrasp(left, socket)" in text and "Contact(peg, socket)" in text

    skeletons = json.loads(report.read_text())
    assert skeletons["failed"] == []
    assert skeletons["skeletons"] == {str(b): SKELETON for b in bags}

    domain = DomainParser()((out / "domain.pddl").read_text())
    actions = {str(a.name) for a in domain.actions}
    assert {"transit", "pick", "transfer", "place", "insert"} <= actions
    streams = parse_streams((out / "stream.pddl").read_text())
    assert any(s.name.startswith("sample-") for s in streams)
    assert "test-biop-grasp" in {s.name for s in streams}
    dataset = SkillDataset.read(out)
    assert set(dataset.skeletons) == {b.name for b in bags}
    assert len(dataset.picks) == 4 and len(dataset.bimanual) == 2
    # the grasps the insertion starts from, for a checkout without the dataset
    tolerance = GraspTolerance(2.0, 0.008)
    grasps = SkillGrasps.read(out / "skill_grasps.json", tolerance)
    assert grasps.roles == {("insert", "left", "socket"), ("insert", "right", "peg")}
    socket_pick = next(p for p in dataset.picks if p.obj == "socket")
    assert grasps.handles("insert", "left", "socket", pose7_to_matrix(socket_pick.grasp))
    (out / "skill_grasps.json").write_text('{"roles": [{"skill": "insert"}]}')
    with pytest.raises(ValueError, match="not a skill grasps file"):
        SkillGrasps.read(out / "skill_grasps.json", tolerance)


def test_the_shipped_domain_and_grasps_are_what_svip_segment_writes(tmp_path) -> None:
    """config/skills/insert is `svip segment data/demos --out ...`'s output: the domain's
    generated parts (here: the insertion's BiHoldGrasp and its test stream) are not hand-made,
    and the planner finds the demonstrated grasps there without the skill dataset."""
    from svip.planning.skill_grasps import load_skill_grasps
    from svip.skills.registry import find_skills

    shipped = find_skills().get("insert")
    text = shipped.domain.read_text()
    assert "(BiHoldGrasp insert left socket ?g_left_socket)" in text
    raw = {"dataset": str(tmp_path / "none"), "max_axis_deg": 2.0, "max_offset_m": 0.008}
    roles = {("insert", "left", "socket"), ("insert", "right", "peg")}
    grasps = load_skill_grasps(raw, roles, files=[shipped.grasps])
    assert grasps is not None and grasps.roles == roles
    assert load_skill_grasps(raw, roles, files=[tmp_path / "none.json"]) is None
    with pytest.raises(ValueError, match="given by two files"):
        load_skill_grasps(raw, roles, files=[shipped.grasps, shipped.grasps])


def test_noisy_depth_gives_the_same_skeleton(noisy, tmp_path) -> None:
    report = tmp_path / "noisy.json"
    result = svip("segment", str(noisy), "--quiet", "--json", str(report))
    assert result.returncode == 0, result.stdout + result.stderr
    skeletons = json.loads(report.read_text())["skeletons"]
    assert len(skeletons) == 2
    assert all(s == SKELETON for s in skeletons.values()), skeletons


@pytest.mark.parametrize("how", ["truncated", "corrupt"])
def test_damaged_bags_give_a_clear_error_naming_the_file(clean, tmp_path, how) -> None:
    good = clean / "episode_0000"
    bad = damaged(good, tmp_path, how)
    result = svip_main("segment", str(bad), "--quiet")
    assert result.returncode != 0
    output = result.stdout + result.stderr
    assert "Traceback" not in output
    assert str(bad) in output and ".mcap" in output, output
    # next to a good bag: the good one is segmented, the bad one reported, exit non-zero
    both = svip_main("segment", str(good), str(bad), "--quiet")
    assert both.returncode == 1 and "Traceback" not in both.stdout + both.stderr
    assert "1 demonstrations segmented, 1 failed" in both.stdout
    # svip graph says the same
    drawn = svip_main("graph", str(bad), "--out", str(tmp_path / "bad.png"))
    assert drawn.returncode == 2 and str(bad) in drawn.stdout
    assert "Traceback" not in drawn.stdout + drawn.stderr
    assert not (tmp_path / "bad.png").exists()


def test_missing_bag_is_a_clear_error(tmp_path) -> None:
    missing = tmp_path / "no_such_bag"
    for command in (["segment", str(missing)], ["graph", str(missing), "--out", "x.png"]):
        result = svip_main(*command)
        assert result.returncode != 0 and f"{missing}: does not exist" in result.stdout
        assert "Traceback" not in result.stdout + result.stderr


def test_graph_draws_the_sequence_into_a_png(clean, tmp_path) -> None:
    out = tmp_path / "pictures" / "seq.png"
    result = svip("graph", str(clean / "episode_0001"), "--out", str(out))
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"wrote {out}" in result.stdout
    assert "skeleton: transit(left) pick(left,socket)" in result.stdout
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 30_000
    assert [p.name for p in out.parent.iterdir()] == ["seq.png"]  # no temporary left behind
    wrong = svip_main("graph", str(clean / "episode_0001"), "--out", str(tmp_path / "seq.jpg"))
    assert wrong.returncode == 2 and "must name a .png file" in wrong.stdout
