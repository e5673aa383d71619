"""`svip train --check` (svip.commands.train_check): a skill's checkpoint trained here matches
the hash the check recomputes from the same data, a manifest recorded from other data is a
mismatch printing both hashes and the retraining command, and missing or incomplete
demonstrations say which command records them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import svip_main
from recorded_demos import record_demos, segmented_skills


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> tuple[Path, Path]:
    base = tmp_path_factory.getbasetemp()
    return record_demos(base, 2), segmented_skills(base, 2)


@pytest.fixture(scope="module")
def q_models(data, tmp_path_factory) -> Path:
    """The insert skill's q generator trained (quick) on the session's two demonstrations."""
    demos, skills = data
    out = tmp_path_factory.mktemp("q-models")
    done = svip_main(
        "train", "--skill", "insert", "--quick", "--parts", "q",
        "--demos", str(demos), "--skills", str(skills), "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    return out


def check_skill(data, out: Path):
    demos, skills = data
    return svip_main(
        "train", "--check", "--skill", "insert", "--out", str(out),
        "--demos", str(demos), "--skills", str(skills),
    )  # fmt: skip


def test_a_checkpoint_trained_on_the_data_matches_and_other_data_does_not(data, q_models):
    recorded = json.loads((q_models / "manifest.json").read_text())["parts"]["q_generator"]
    done = check_skill(data, q_models)
    assert done.returncode == 0, done.stdout + done.stderr
    line = next(x for x in done.stdout.splitlines() if "q_generator.pt:" in x)
    assert f"q_generator.pt: match (manifest {recorded['data_hash']}, " in line
    assert f"today's data {recorded['data_hash']})" in line
    assert done.stdout.splitlines()[-1] == "1 match"

    # the same checkpoint, its manifest from other data (a hash training did not write here)
    other = q_models.parent / "q-models-other"
    other.mkdir(exist_ok=True)
    manifest = json.loads((q_models / "manifest.json").read_text())
    manifest["parts"]["q_generator"]["data_hash"] = "0123456789abcdef"
    (other / "manifest.json").write_text(json.dumps(manifest))
    (other / "q_generator.pt").write_bytes((q_models / "q_generator.pt").read_bytes())
    done = check_skill(data, other)
    assert done.returncode == 1
    line = next(x for x in done.stdout.splitlines() if "q_generator.pt:" in x)
    assert f"mismatch (manifest 0123456789abcdef, today's data {recorded['data_hash']})" in line
    assert f"rebuild: `svip train --skill insert --out {other} --parts q`" in line


def test_missing_or_incomplete_demonstrations_name_the_recording_command(data, tmp_path):
    demos, _ = data
    folder = tmp_path / "dp"
    folder.mkdir()
    episodes = ["episode_0000", "episode_0001", "episode_0002"]  # one more than recorded
    manifest = {"baseline": "dp", "data_hash": "2aa97f646d40e98a", "seed": 0, "episodes": episodes}
    (folder / "manifest.json").write_text(json.dumps(manifest))

    done = svip_main("train", "--check", "--baseline", "dp", "--out", str(tmp_path),
                     "--demos", str(demos))  # fmt: skip
    assert done.returncode == 1
    assert f"{demos} holds 2 of its 3 episodes (first missing: episode_0002)" in done.stdout
    assert f"record them with `svip demos --out {demos}`" in done.stdout

    missing = tmp_path / "no-demos"
    done = svip_main("train", "--check", "--baseline", "dp", "--out", str(tmp_path),
                     "--demos", str(missing))  # fmt: skip
    assert done.returncode == 1
    assert "dp.pt: no data (manifest 2aa97f646d40e98a, today's data -;" in done.stdout
    assert f"record them with `svip demos --out {missing}`" in done.stdout
    assert done.stdout.splitlines()[-1] == "1 no data"
