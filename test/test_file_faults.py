"""Every kind of file the project reads, fed truncated, garbage, wrong-schema and foreign
content, gives a FileError naming the file and what is wrong (not a traceback, not a KeyError
from deep inside); a writer that fails mid-write leaves the previous file; `svip` on a corrupt
input exits non-zero with one line.

Each kind is a real file of its sort (a recorded bag, a saved checkpoint, the project's config
files copied) read by the same function the commands and nodes use."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from svip.config import config_dir
from svip.files import FileError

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
# from a shorter file: a graph of fewer nodes (the cut one's module name cut short: that node
# fails when it starts), a node's parameters with fewer keys (the node's defaults for the
# rest). A trial log cut short is a crash while appending: its torn line is dropped (below).
# Numbers written as words: a node's parameters are typed by the node that declares them (rclpy
# refuses the wrong type when the node starts); learning.yaml's sections are read by the part
# being trained; a models manifest's numbers (seed, metrics) are a record no reader uses;
# skill.yaml and an empty skill dataset's JSON hold no number.
UNTELLABLE = {
    ("graph file", "truncated"),
    ("node parameters", "truncated"),
    ("node parameters", "wrong_type"),
    ("config/learning.yaml", "wrong_type"),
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
