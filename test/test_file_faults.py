"""Every kind of file the project reads, fed truncated, garbage, wrong-schema and foreign
content, gives a FileError naming the file and what is wrong (not a traceback, not a KeyError
from deep inside); a writer that fails mid-write leaves the previous file; `svip` on a corrupt
input exits non-zero with one line.

Each kind is a real file of its sort (a recorded bag, a saved checkpoint, the project's config
files copied) read by the same function the commands and nodes use."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from svip.config import config_dir
from svip.files import (
    FileError,
    stale_temporaries,
    write_atomic,
    write_bytes_atomic,
    write_folder_atomic,
    write_json_atomic,
    write_text_atomic,
)

CONFIG = config_dir()
SKILL = CONFIG / "skills" / "insert"
FAULTS = ("truncated", "garbage", "wrong_schema", "wrong_type", "foreign")
GARBAGE = np.random.default_rng(13).integers(0, 256, 3000, dtype=np.uint8).tobytes()


@dataclass(frozen=True)
class Kind:
    """A kind of file: `make(tmp)` puts a good one under tmp and returns (the file to damage,
    a call that reads it as the project does); `text` is its format ('json', 'yaml' or
    'binary'), which decides what wrong-schema and foreign content are."""

    name: str
    make: Callable[[Path], tuple[Path, Callable[[], object]]]
    text: str


def _copy(source: Path, tmp: Path, name: str | None = None) -> Path:
    target = tmp / (name or source.name)
    shutil.copyfile(source, target)
    return target


# -- the kinds ------------------------------------------------------------------------------------
def _bag(tmp: Path) -> Path:
    from svip.bags import EpisodeWriter, GripperSample

    bag = tmp / "episode_0003"
    with EpisodeWriter(bag, setup="id", seed=3) as writer:
        for i in range(30):
            writer.write_step(
                i * 0.02, np.zeros(14), np.zeros(14), {}, {"left": GripperSample(np.zeros(3), 1)}, 0
            )
        writer.set_success(True)
    return bag


def _bag_mcap(tmp):
    from svip.bags import read_episode

    bag = _bag(tmp)
    return next(bag.glob("*.mcap")), lambda: read_episode(bag)


def _bag_metadata(tmp):
    from svip.bags import read_episode

    bag = _bag(tmp)
    return bag / "metadata.yaml", lambda: read_episode(bag)


def _bare_mcap(tmp):
    from svip.bags import read_episode

    mcap = shutil.move(next(_bag(tmp).glob("*.mcap")), tmp / "episode.mcap")
    return Path(mcap), lambda: read_episode(mcap)


def _demos_index(tmp):
    from svip.bags import index_entry, read_index, write_index

    bag = _bag(tmp)
    write_index(tmp, [index_entry(bag)])
    return tmp / "index.json", lambda: read_index(tmp)


def _checkpoint(tmp):
    from svip.learning.checkpoint import load_model

    path = _copy(SKILL / "models" / "validator.pt", tmp)
    return path, lambda: load_model(path, "validator")


def _models_manifest(tmp):
    from svip.learning.skill_models import LearnedSkillModels

    models = tmp / "models"
    shutil.copytree(SKILL / "models", models, ignore=shutil.ignore_patterns("policy*", "*.png"))
    return models / "manifest.json", lambda: LearnedSkillModels.load(models, "insert")


def _policy_manifest(tmp):
    from svip.execution.skill_policies import SkillPolicies

    models = tmp / "models"
    models.mkdir()
    _copy(SKILL / "models" / "manifest.json", models)
    return models / "manifest.json", lambda: SkillPolicies({"insert": models})


def _baseline(tmp):
    from svip.baselines.checkpoints import load_baseline

    folder = tmp / "dp"
    folder.mkdir()
    path = _copy(CONFIG / "baselines" / "dp" / "dp.pt", folder)
    return path, lambda: load_baseline(folder, "dp")


def _skill_dataset(file: str):
    def make(tmp):
        from svip.scene_graph.dataset import SkillDataset

        SkillDataset().write(tmp)
        return tmp / file, lambda: SkillDataset.read(tmp)

    return make


def _effect(tmp):
    from svip.skills.effects import read_effects

    path = _copy(SKILL / "effect.json", tmp)
    return path, lambda: read_effects(path)


def _skill_grasps(tmp):
    from svip.planning.skill_grasps import GraspTolerance, SkillGrasps

    path = _copy(SKILL / "skill_grasps.json", tmp)
    tolerance = GraspTolerance.from_config({"max_axis_deg": 30, "max_offset_m": 0.02})
    return path, lambda: SkillGrasps.read(path, tolerance)


def _pddl(file: str):
    def make(tmp):
        from svip.planning.tamp import load_domain
        from svip.skills.registry import SkillFolder

        folder = tmp / "insert"
        shutil.copytree(SKILL, folder, ignore=shutil.ignore_patterns("models"))
        return folder / file, lambda: load_domain(SkillFolder.read(folder))

    return make


def _skill_yaml(tmp):
    from svip.skills.registry import SkillFolder

    folder = tmp / "insert"
    shutil.copytree(SKILL, folder, ignore=shutil.ignore_patterns("models"))
    return folder / "skill.yaml", lambda: SkillFolder.read(folder)


def _graph(tmp):
    from svip.launch.spec import load_graph

    path = _copy(CONFIG / "graphs" / "cell.yaml", tmp)
    return path, lambda: load_graph(path)


def _node_params(tmp):
    from svip.launch.spec import node_parameters

    path = _copy(CONFIG / "nodes" / "planner.yaml", tmp)
    return path, lambda: node_parameters(path, "planner")


def _trial_log(tmp):
    from svip.evaluation.tables import TrialLog

    path = tmp / "svip_id.jsonl"
    log = TrialLog(path)
    for seed in (5, 6):
        log.append({"seed": seed, "success": True, "steps": 40})
    return path, lambda: log.records()


def _config(file: str, read: Callable[[Path], object]):
    def make(tmp):
        path = _copy(CONFIG / file, tmp)
        return path, lambda: read(path)

    return make


def _in_config_copy(file: str, read: Callable[[], object]):
    """A file found through the configuration folder (a task's setups): the folder is copied and
    $SVIP_CONFIG_DIR names the copy."""

    def make(tmp):
        copy = tmp / "config"
        shutil.copytree(CONFIG, copy, ignore=shutil.ignore_patterns("skills", "baselines"))
        return copy / file, lambda: _with_config_dir(copy, read)

    return make


def _with_config_dir(folder: Path, read: Callable[[], object]) -> object:
    import os

    before = os.environ.get("SVIP_CONFIG_DIR")
    os.environ["SVIP_CONFIG_DIR"] = str(folder)
    try:
        return read()
    finally:
        if before is None:
            del os.environ["SVIP_CONFIG_DIR"]
        else:
            os.environ["SVIP_CONFIG_DIR"] = before


def _setups() -> object:
    from svip.cell.setups import sample_setup, setup_names

    return [sample_setup(name, 0) for name in setup_names()]


def _loaders() -> dict[str, Callable[[Path], object]]:
    from svip.bags.settings import RecordingConfig
    from svip.baselines.settings import BaselineSettings
    from svip.benchmarks.faults import FaultSettings
    from svip.cell.cell_config import cell_config
    from svip.cell.objects import load_object_registry
    from svip.cell.tasks import load_task_registry
    from svip.console.settings import ConsoleSettings
    from svip.demos.scripted import script_settings
    from svip.evaluation.referee import RefereeSettings
    from svip.evaluation.tables import TablesSettings
    from svip.execution.executive import ExecutiveSettings
    from svip.learning.fitting import learning_config
    from svip.perception.settings import load_perception_config
    from svip.planning.streams import StreamSettings
    from svip.scene_graph.settings import load_scene_graph_config
    from svip.skills.effects import load_effect_settings

    return {
        "objects.yaml": load_object_registry,
        "tasks.yaml": load_task_registry,
        "cell.yaml": cell_config,
        "recording.yaml": RecordingConfig.load,
        "scene_graph.yaml": load_scene_graph_config,
        "perception.yaml": load_perception_config,
        "effects.yaml": load_effect_settings,
        "learning.yaml": learning_config,
        "planner.yaml": StreamSettings.load,
        "executive.yaml": ExecutiveSettings.load,
        "evaluation.yaml": RefereeSettings.load,
        "tables.yaml": TablesSettings.load,
        "faults.yaml": FaultSettings.load,
        "console.yaml": ConsoleSettings.load,
        "baselines.yaml": BaselineSettings.load,
        "demos.yaml": script_settings,
    }


def _kinds() -> list[Kind]:
    kinds = [
        Kind("bag .mcap in its folder", _bag_mcap, "binary"),
        Kind("bag metadata.yaml", _bag_metadata, "yaml"),
        Kind("bare .mcap", _bare_mcap, "binary"),
        Kind("demos index.json", _demos_index, "json"),
        Kind("checkpoint .pt", _checkpoint, "binary"),
        Kind("baseline checkpoint .pt", _baseline, "binary"),
        Kind("models manifest.json", _models_manifest, "json"),
        Kind("models manifest.json (policies)", _policy_manifest, "json"),
        Kind("effect.json", _effect, "json"),
        Kind("skill_grasps.json", _skill_grasps, "json"),
        Kind("domain.pddl", _pddl("domain.pddl"), "pddl"),
        Kind("stream.pddl", _pddl("stream.pddl"), "pddl"),
        Kind("skill_dataset.json", _skill_dataset("skill_dataset.json"), "json"),
        Kind("skill_dataset.npz", _skill_dataset("skill_dataset.npz"), "binary"),
        Kind("skill.yaml", _skill_yaml, "yaml"),
        Kind("graph file", _graph, "yaml"),
        Kind("node parameters", _node_params, "yaml"),
        Kind("trial log (resumed)", _trial_log, "jsonl"),
        Kind("setups.yaml", _in_config_copy("setups.yaml", _setups), "yaml"),
    ]
    kinds += [Kind(f"config/{f}", _config(f, read), "yaml") for f, read in _loaders().items()]
    return kinds


KINDS = {k.name: k for k in _kinds()}
# The first half of these is a well-formed file of the right shape, which no reader can tell
# from a shorter file: a node's parameters with fewer keys (the node's defaults for the rest),
# and cell.yaml, whose half ends after its first node's entry: a graph of the bridge alone (its
# half once ended inside a module name, which load_graph found missing; a comment added above
# moved the cut). A trial log cut short is a crash while appending: its torn line is dropped
# (below).
# Numbers written as words: a node's parameters are typed by the node that declares them (rclpy
# refuses the wrong type when the node starts); a models manifest's numbers (seed, metrics) are
# a record no reader uses; skill.yaml and an empty skill dataset's JSON hold no number.
UNTELLABLE = {
    ("node parameters", "truncated"),
    ("graph file", "truncated"),
    ("node parameters", "wrong_type"),
    ("models manifest.json", "wrong_type"),
    ("models manifest.json (policies)", "wrong_type"),
    ("skill.yaml", "wrong_type"),
    ("skill_dataset.json", "wrong_type"),
}
RECOVERED = {("trial log (resumed)", "truncated")}
CASES = [
    (kind, fault)
    for kind, spec in KINDS.items()
    for fault in FAULTS
    if (kind, fault) not in UNTELLABLE | RECOVERED
    and (fault != "wrong_type" or spec.text in ("json", "yaml"))
]


# -- the faults -----------------------------------------------------------------------------------
def damage(path: Path, fault: str, text: str) -> None:
    data = path.read_bytes()
    if fault == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif fault == "garbage":
        path.write_bytes(GARBAGE)
    elif fault == "wrong_type" and text == "json":
        path.write_text(json.dumps(_numbers_as_words(json.loads(data))))
    elif fault == "wrong_type":
        path.write_text(yaml.safe_dump(_numbers_as_words(yaml.safe_load(data))))
    elif fault == "wrong_schema":
        path.write_bytes(_wrong_schema(text))
    else:
        path.write_bytes(_foreign(text))


def _numbers_as_words(value: object) -> object:
    """The document with every number a word: the right keys, values of the wrong type."""
    if isinstance(value, dict):
        return {k: _numbers_as_words(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_numbers_as_words(v) for v in value]
    if isinstance(value, int | float) and not isinstance(value, bool):
        return "many"
    return value


def _wrong_schema(text: str) -> bytes:
    """Valid content of the file's own format that is not what the file should hold."""
    if text in ("json", "jsonl"):
        return b'{"unexpected": [1, 2, 3]}\n'
    if text == "yaml":
        return b"unexpected:\n  - 1\n  - two\n"
    if text == "pddl":
        return b"(define (domain other) (:requirements :strips) (:predicates (p)))\n"
    buffer = __import__("io").BytesIO()  # binary: a torch file of another shape
    torch.save({"format": "someone-else/1", "weights": torch.zeros(3)}, buffer)
    return buffer.getvalue()


def _foreign(text: str) -> bytes:
    """Another kind's good file: a YAML config where JSON or PDDL belongs, JSON where YAML, a
    picture (PNG) where a bag or a checkpoint belongs."""
    if text in ("json", "jsonl", "pddl"):
        return (CONFIG / "objects.yaml").read_bytes()
    if text == "yaml":
        return (SKILL / "effect.json").read_bytes()[:4000]
    return (SKILL / "models" / "validator_loss.png").read_bytes()


def read_damaged(kind: Kind, fault: str, tmp: Path) -> tuple[Path, BaseException | None]:
    """Make the kind's file, damage it, read it: (the file, what reading raised)."""
    path, read = kind.make(tmp)
    damage(path, fault, kind.text)
    try:
        read()
    except BaseException as exc:  # the test reports whatever it was
        return path, exc
    return path, None


# -- tests ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(("kind", "fault"), CASES)
def test_a_damaged_file_is_a_file_error_naming_it(kind: str, fault: str, tmp_path: Path) -> None:
    path, raised = read_damaged(KINDS[kind], fault, tmp_path)
    assert raised is not None, f"{kind} {fault}: read without an error"
    assert isinstance(raised, FileError), f"{kind} {fault}: {type(raised).__name__}: {raised}"
    message = str(raised)
    assert "\n" not in message
    named = {str(path), str(path.parent)}  # a bag's error names its folder
    assert any(name in message for name in named), f"{kind} {fault}: {message}"
    problem = message.split(": ", 1)[-1]
    assert len(problem) > 8, f"{kind} {fault}: says nothing of the problem: {message}"


def test_a_trial_log_cut_mid_line_keeps_its_whole_lines(tmp_path: Path) -> None:
    path, read = _trial_log(tmp_path)
    whole = path.read_bytes()
    path.write_bytes(whole + b'{"seed": 7, "succ')  # a crash while appending seed 7
    assert sorted(read()) == [5, 6]
    assert path.read_bytes() == whole  # the torn line is cut, so the next append starts clean


# -- writers --------------------------------------------------------------------------------------
class _Unpicklable:
    def __reduce__(self):
        raise RuntimeError("injected: the data ran out mid-write")


def _failing_writers(tmp: Path) -> dict[str, Callable[[Path], object]]:
    """Writers of each sort (text, JSON, a torch file, a folder), each failing part way."""

    def half_then_raise(target: Path) -> None:
        with target.open("wb") as f:
            f.write(b"x" * 100_000)
            raise RuntimeError("injected: the data ran out mid-write")

    def torch_file(target: Path) -> None:
        torch.save({"weights": torch.zeros(50_000), "then": _Unpicklable()}, target)

    def folder(target: Path) -> None:
        (target / "metadata.yaml").write_text("half a bag\n")
        raise RuntimeError("injected: the recording died")

    return {
        "bytes": lambda p: write_atomic(p, half_then_raise),
        "json": lambda p: write_json_atomic(p, {"good": [1, 2], "bad": object()}),
        "torch": lambda p: write_atomic(p, torch_file),
        "folder": lambda p: write_folder_atomic(p, folder),
    }


@pytest.mark.parametrize("writer", ["bytes", "json", "torch", "folder"])
def test_a_writer_that_fails_leaves_the_previous_file_and_no_temporary(
    writer: str, tmp_path: Path
) -> None:
    target = tmp_path / ("bag" if writer == "folder" else f"out.{writer}")
    if writer == "folder":
        write_folder_atomic(target, lambda t: (t / "metadata.yaml").write_text("the old bag\n"))
    else:
        write_text_atomic(target, "the old content\n")
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises((RuntimeError, TypeError)):
        _failing_writers(tmp_path)[writer](target)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no temporary left
    old = (target / "metadata.yaml") if writer == "folder" else target
    assert old.read_text() in ("the old bag\n", "the old content\n")


_KILLED_WRITER = """
import sys
from pathlib import Path
from svip.files import write_atomic, write_folder_atomic

def chunks(f):
    for i in range(64):
        f.write(bytes([i]) * 1_000_000)
        if i == 3:
            f.flush()
            print("writing", flush=True)
            sys.stdin.readline()  # blocks: the test kills this process here

def file(tmp):
    with tmp.open("wb") as f:
        chunks(f)

def folder(tmp):
    with (tmp / "data.bin").open("wb") as f:
        chunks(f)

target = Path(sys.argv[2])
if sys.argv[1] == "file":
    write_atomic(target, file)
else:
    write_folder_atomic(target, folder)
"""


@pytest.mark.parametrize("what", ["file", "folder"])
def test_a_writer_killed_mid_write_leaves_the_previous_file(what: str, tmp_path: Path) -> None:
    """SIGKILL while a 64 MB file is half written: the target keeps its old content; the dead
    writer's temporary file is hidden, known as stale, and the next write removes it."""
    target = tmp_path / ("data" if what == "folder" else "data.bin")
    old = target / "data.bin" if what == "folder" else target
    if what == "folder":
        write_folder_atomic(target, lambda t: (t / "data.bin").write_bytes(b"old"))
    else:
        write_bytes_atomic(target, b"old")
    child = subprocess.Popen(
        [sys.executable, "-c", _KILLED_WRITER, what, str(target)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert child.stdout.readline().strip() == "writing"
    finally:
        child.kill()
        child.wait(timeout=60)
    assert child.returncode == -signal.SIGKILL
    assert old.read_bytes() == b"old"
    leftovers = [p for p in tmp_path.iterdir() if p != target]
    assert leftovers and all(p.name.startswith(".") for p in leftovers)
    assert stale_temporaries(target) == leftovers
    if what == "folder":
        write_folder_atomic(target, lambda t: (t / "data.bin").write_bytes(b"new"))
    else:
        write_bytes_atomic(target, b"new")
    assert old.read_bytes() == b"new"
    assert [p.name for p in tmp_path.iterdir()] == [target.name]


def test_a_checkpoint_that_fails_to_save_keeps_the_previous_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """torch.save dies half way through the file (the disk filled, say)."""
    import io

    from svip.learning.checkpoint import load_model, manifest_path, save_checkpoint

    path = _copy(SKILL / "models" / "validator.pt", tmp_path)
    model, manifest = load_model(path, "validator")
    before = path.read_bytes()
    real_save = torch.save

    def half_save(obj: object, f: Path) -> None:
        whole = io.BytesIO()
        real_save(obj, whole)
        Path(f).write_bytes(whole.getvalue()[: len(whole.getvalue()) // 2])
        raise OSError(28, "No space left on device (injected)")

    monkeypatch.setattr(torch, "save", half_save)
    with pytest.raises(OSError, match="injected"):
        save_checkpoint(path, model, manifest)
    assert path.read_bytes() == before and not manifest_path(path).exists()
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


# -- the command line -----------------------------------------------------------------------------
def svip(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    import os

    return subprocess.run(
        [sys.executable, "-m", "svip.cli", *args], capture_output=True, text=True,
        timeout=600, env={**os.environ, **(env or {})},
    )  # fmt: skip


def _one_clear_line(result: subprocess.CompletedProcess, path: Path) -> str:
    """The line of the command's output that names `path`; there is no traceback."""
    text = result.stdout + result.stderr
    assert result.returncode != 0, text
    assert "Traceback" not in text, text
    lines = [line for line in text.splitlines() if str(path) in line]
    assert len(lines) == 1, text
    return lines[0]


def test_svip_on_a_corrupt_config_file_says_which_in_one_line(tmp_path: Path) -> None:
    copy = tmp_path / "config"
    shutil.copytree(CONFIG, copy, ignore=shutil.ignore_patterns("skills", "baselines"))
    (copy / "objects.yaml").write_bytes(GARBAGE)
    result = svip("render", "--out", str(tmp_path / "x.png"), env={"SVIP_CONFIG_DIR": str(copy)})
    line = _one_clear_line(result, copy / "objects.yaml")
    assert line.startswith("svip render: ") and "not a YAML text file" in line
    assert result.returncode == 2


def test_svip_segment_on_a_corrupt_bag_says_which_in_one_line(tmp_path: Path) -> None:
    bag = _bag(tmp_path)
    damage(next(bag.glob("*.mcap")), "truncated", "binary")
    line = _one_clear_line(svip("segment", str(bag), "--quiet"), bag)
    assert "cannot read" in line


def test_svip_launch_on_a_corrupt_graph_says_which_in_one_line(tmp_path: Path) -> None:
    graph, _ = _graph(tmp_path)
    damage(graph, "wrong_schema", "yaml")
    line = _one_clear_line(svip("launch", str(graph)), graph)
    assert "'nodes' must be a non-empty list" in line


def test_svip_train_on_a_corrupt_manifest_stops_before_training(tmp_path: Path) -> None:
    """The manifest is read before any part is trained, so nothing in the folder is replaced."""
    from svip.scene_graph.dataset import SkillDataset

    manifest, _ = _models_manifest(tmp_path)
    damage(manifest, "truncated", "json")
    SkillDataset().write(tmp_path / "dataset")
    before = {p.name: p.read_bytes() for p in manifest.parent.iterdir()}
    result = svip(
        "train", "--skill", "insert", "--parts", "q", "--quick",
        "--out", str(manifest.parent), "--skills", str(tmp_path / "dataset"),
    )  # fmt: skip
    line = _one_clear_line(result, manifest)
    assert "not valid JSON" in line and "svip train --skill insert" in line
    assert {p.name: p.read_bytes() for p in manifest.parent.iterdir()} == before


def test_svip_demos_indexes_its_bags_anew_when_the_index_is_corrupt(tmp_path: Path) -> None:
    """The index is derived from the bags: a corrupt one is rebuilt from them, and the bag it
    lost track of is neither recorded over nor recorded again."""
    from svip.bags import read_index

    index, _ = _demos_index(tmp_path)
    bag = tmp_path / "episode_0003"
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    damage(index, "garbage", "json")
    result = svip("demos", "--n", "1", "--seed", "3", "--out", str(tmp_path))
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"{index}: not text" in result.stdout and "indexing the 1 bags" in result.stdout
    assert "1 episodes already" in result.stdout
    assert [e.file for e in read_index(tmp_path)] == ["episode_0003"]
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
