"""The dataset index: one JSON file listing a folder's episode bags, written atomically."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from svip.bags.layout import META_KEYS, PART_SUFFIX
from svip.bags.reader import read_custom_data
from svip.bags.settings import RecordingConfig
from svip.files import FileError, read_json, write_json_atomic

INDEX_FORMAT = "svip-dataset-index/1"
REINDEX_HINT = "run `svip demos --out DIR` on its folder: it indexes the bags there anew"


class DatasetIndexError(FileError):
    """An index file is missing or malformed; the message names the file and the problem."""


@dataclass(frozen=True)
class IndexEntry:
    """One episode of a dataset: its bag folder (relative to the dataset folder) and summary."""

    file: str
    setup: str
    seed: int
    success: bool
    steps: int
    size_bytes: int


def index_path(directory: str | Path, config: RecordingConfig | None = None) -> Path:
    cfg = config if config is not None else RecordingConfig.load()
    return Path(directory) / cfg.index_file


def bag_size(bag: str | Path) -> int:
    """Total size in bytes of the files of a bag folder."""
    return sum(p.stat().st_size for p in Path(bag).rglob("*") if p.is_file())


def index_entry(bag: str | Path) -> IndexEntry:
    """The index entry of a bag, from its metadata alone (fast; the bag must be complete)."""
    path = Path(bag)
    custom = read_custom_data(path)
    return IndexEntry(
        file=path.name,
        setup=custom[META_KEYS["setup"]],
        seed=int(custom[META_KEYS["seed"]]),
        success=custom[META_KEYS["success"]] == "true",
        steps=int(custom[META_KEYS["steps"]]),
        size_bytes=bag_size(path),
    )


def write_index(
    directory: str | Path, entries: Sequence[IndexEntry], config: RecordingConfig | None = None
) -> Path:
    """Write the index of `directory` atomically (temporary file + os.replace); returns it."""
    names = [e.file for e in entries]
    if duplicates := sorted({n for n in names if names.count(n) > 1}):
        raise ValueError(f"index entries name the same bag more than once: {duplicates}")
    target = index_path(directory, config)
    document = {"format": INDEX_FORMAT, "episodes": [asdict(e) for e in entries]}
    return write_json_atomic(target, document)


def entries_of_bags(directory: str | Path) -> tuple[list[IndexEntry], list[str]]:
    """The index entries of the finished bags in `directory` (from their metadata, in name
    order), and the problem of each folder that is not a readable bag (an unfinished '.part'
    recording is neither)."""
    entries, problems = [], []
    for folder in sorted(p for p in Path(directory).iterdir() if p.is_dir()):
        if folder.name.endswith(PART_SUFFIX) or folder.name.startswith("."):
            continue
        try:
            entries.append(index_entry(folder))
        except FileError as exc:
            problems.append(str(exc))
    return entries, problems


def read_index(
    directory: str | Path, *, check_files: bool = True, config: RecordingConfig | None = None
) -> list[IndexEntry]:
    """The entries of a dataset's index; with check_files, every listed bag must exist."""
    path = index_path(directory, config)
    if not path.is_file():
        raise DatasetIndexError(f"{path}: no dataset index", REINDEX_HINT)
    try:
        document = read_json(path, "a dataset index")
    except FileError as exc:
        raise DatasetIndexError(exc.reason, REINDEX_HINT) from exc
    if not isinstance(document, dict) or document.get("format") != INDEX_FORMAT:
        raise DatasetIndexError(
            f"{path}: not a dataset index (format {INDEX_FORMAT!r} expected)", REINDEX_HINT
        )
    entries = [_entry(path, i, raw) for i, raw in enumerate(document.get("episodes", []))]
    if check_files and (
        missing := [e.file for e in entries if not (path.parent / e.file).is_dir()]
    ):
        raise DatasetIndexError(f"{path}: listed bags are missing: {missing}")
    return entries


def _entry(path: Path, position: int, raw: object) -> IndexEntry:
    types = {f.name: f.type for f in fields(IndexEntry)}
    if not isinstance(raw, dict) or set(raw) != set(types):
        raise DatasetIndexError(
            f"{path}: episode {position} must have exactly the keys {sorted(types)}"
        )
    checks = {"str": str, "int": int, "bool": bool}
    for key, type_name in types.items():
        value = raw[key]
        wrong_bool = type_name == "int" and isinstance(value, bool)
        if not isinstance(value, checks[type_name]) or wrong_bool:
            raise DatasetIndexError(
                f"{path}: episode {position}: '{key}' must be {type_name}, got {value!r}"
            )
    return IndexEntry(**raw)
