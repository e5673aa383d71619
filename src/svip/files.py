"""Files the project writes and reads.

Writing: a crash never leaves a half-written file behind. The content goes to a temporary file
in the target's folder (a hidden name that says whose it is), is flushed to disk, and then
replaces the target in one step (os.replace); a folder is built under a temporary name and then
renamed onto its place. Readers see the old file or the new one, never a part of either. A
writer killed outright (SIGKILL, power loss) cannot remove its temporary file; the next write
to the same target removes those of dead writers.

Reading: a file that is missing, truncated, corrupt, foreign or not of the expected shape is a
FileError (or one of its kinds: ConfigError, BagError, CheckpointError, ...) whose message names
the file and what is wrong, on one line, with the command that makes it anew where one does.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

# mkstemp-like files are readable by their owner only; written files get the usual mode instead
# (read once, at import: os.umask can only be read by setting it)
_UMASK = os.umask(0o022)
os.umask(_UMASK)
_MODE = 0o666 & ~_UMASK
_TMP = ".tmp"


class FileError(ValueError):
    """A file cannot be used: the message names it and the problem; `hint`, where a command
    makes the file anew, says which (e.g. "run `svip train --skill insert`"). The text is one
    line (a parser's multi-line report is joined), the hint after a semicolon."""

    def __init__(self, message: str, hint: str | None = None) -> None:
        self.reason = " ".join(str(message).split())
        self.hint = hint
        super().__init__(self.reason if hint is None else f"{self.reason}; {hint}")


def _temp_path(path: Path) -> Path:
    """A hidden sibling of `path` naming the writing process (so that a later writer can tell a
    dead writer's leftover), with the target's suffix (writers such as matplotlib pick the
    format from it)."""
    return path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}{_TMP}{path.suffix}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def stale_temporaries(path: str | Path) -> list[Path]:
    """The temporary files or folders of writes to `path` whose writer is no longer running."""
    path = Path(path)
    prefix, end = f".{path.name}.", f"{_TMP}{path.suffix}"
    if not path.parent.is_dir():
        return []
    stale = []
    for entry in path.parent.iterdir():
        name = entry.name
        if not (name.startswith(prefix) and name.endswith(end)):
            continue
        pid = name[len(prefix) : len(name) - len(end)].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            stale.append(entry)
    return stale


def _sweep(path: Path) -> None:
    for entry in stale_temporaries(path):
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_tree(root: Path) -> None:
    """Flush every file and folder under `root` (and root itself) to disk."""
    for folder, _dirs, files in os.walk(root):
        for name in files:
            _fsync(Path(folder) / name)
        _fsync(Path(folder))


def write_atomic(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Run `write(tmp)` on a temporary path beside `path`, then move it onto `path`. If `write`
    raises, `path` keeps what it held and the temporary file is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _sweep(path)
    tmp = _temp_path(path)
    try:
        write(tmp)
        _fsync(tmp)
        os.chmod(tmp, _MODE)
        os.replace(tmp, path)
        _fsync(path.parent)  # the rename itself, for a crash right after
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    return write_atomic(path, lambda tmp: tmp.write_bytes(data))


def write_text_atomic(path: str | Path, text: str) -> Path:
    return write_atomic(path, lambda tmp: tmp.write_text(text))


def write_json_atomic(path: str | Path, document: Any, **dumps: Any) -> Path:
    """JSON (indent 1 unless told otherwise) with a final newline."""
    dumps.setdefault("indent", 1)
    return write_text_atomic(path, json.dumps(document, **dumps) + "\n")


def write_folder_atomic(path: str | Path, build: Callable[[Path], None]) -> Path:
    """Run `build(tmp)` on an empty temporary folder beside `path`, then put it in the place of
    `path` (one atomic exchange where a folder is already there, so that a reader never finds
    it missing). If `build` raises, `path` keeps what it held and the temporary folder is
    removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _sweep(path)
    tmp = _temp_path(path)
    tmp.mkdir()
    try:
        build(tmp)
        fsync_tree(tmp)
        if path.exists():
            _exchange(tmp, path)  # tmp now holds the old folder, removed below
        else:
            os.rename(tmp, path)
        _fsync(path.parent)
    finally:
        if tmp.is_dir() and not tmp.is_symlink():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
    return path


_RENAME_EXCHANGE = 2  # linux/fs.h
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> None:
    """Swap two paths in one step (Linux renameat2 RENAME_EXCHANGE); where the system has no
    such call, two renames (a crash between them leaves `b` under a's temporary name)."""
    import ctypes
    import ctypes.util

    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    call = getattr(libc, "renameat2", None)
    if call is not None:
        done = call(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
        if done == 0:
            return
    aside = _temp_path(b)
    os.rename(b, aside)
    os.rename(a, b)
    os.rename(aside, a)


def read_json(path: str | Path, what: str, hint: str | None = None) -> Any:
    """The JSON document in `path`; a FileError naming the file when it is missing, unreadable,
    not text or not JSON (`what`: what the file should be, for the message)."""
    path = Path(path)
    if not path.is_file():
        raise FileError(f"{path}: not found ({what} expected)", hint)
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise FileError(f"{path}: cannot read {what} ({exc.strerror})", hint) from exc
    except UnicodeDecodeError as exc:
        raise FileError(f"{path}: not text, so not {what} (byte {exc.start})", hint) from exc
    except json.JSONDecodeError as exc:
        early = ", the text ends early: truncated" if exc.pos >= len(exc.doc.rstrip()) else ""
        where = f"{exc.msg}, line {exc.lineno}{early}"
        raise FileError(f"{path}: not valid JSON ({where}), so not {what}", hint) from exc


def checked_document(
    doc: Any, path: str | Path, form: str, keys: set[str], what: str, episode: bool = False
) -> dict:
    """`doc` if it is a JSON object of format `form` with every key of `keys` (and with
    `episode`, a token, a non-empty string, under "episode"); else a FileError naming the file
    and what it lacks (`what`: what the file should be). The shape of the nodes' saved states
    (the bridge's cell, the monitor's held account, the executive's held record)."""
    if not isinstance(doc, dict) or doc.get("format") != form:
        raise FileError(f"{path}: not {what} (no 'format': {form!r})")
    if missing := sorted(keys - set(doc)):
        raise FileError(f"{path}: {what} without {missing}")
    if episode and not (isinstance(doc["episode"], str) and doc["episode"]):
        raise FileError(f"{path}: {what} with a bad value (its episode is not a token)")
    return doc


def floats(values: Any) -> list[float]:
    """An array's numbers as a flat JSON list (a saved state's vectors and poses)."""
    return [float(v) for v in np.asarray(values, dtype=float).reshape(-1)]


def finite_numbers(values: Any, size: int, what: str) -> np.ndarray:
    """`size` finite numbers read back from a saved state; a ValueError naming `what`."""
    out = np.asarray(values, dtype=float)
    if out.shape != (size,) or not np.all(np.isfinite(out)):
        raise ValueError(f"{what}: expected {size} finite numbers, got {values!r}")
    return out


class JsonStateFile:
    """A node's saved state, one JSON document `name` in `folder`: `read()` is the state
    `parse(document, path)` makes of it (None when there is no file; FileError naming the file
    when it is not JSON or `parse` refuses it), `write_document(doc)` replaces it in one step,
    flushed (write_json_atomic: a node killed mid-write leaves the last one whole)."""

    def __init__(
        self, folder: str | Path, name: str, what: str, parse: Callable[[Any, Path], Any]
    ) -> None:
        self.folder = Path(folder)
        self.path = self.folder / name
        self.what, self._parse = what, parse

    def read(self) -> Any:
        if not self.path.exists():
            return None
        return self._parse(read_json(self.path, self.what), self.path)

    def write_document(self, document: Any) -> None:
        write_json_atomic(self.path, document, indent=None)


def reraised_naming(path: str | Path, exc: Exception, hint: str | None = None) -> FileError:
    """A FileError for a parser's error while reading `path`: its message, preceded by the file
    where the message does not already name it."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, KeyError) and not isinstance(exc, FileError):
        text = f"missing key {text}"
    return FileError(text if str(path) in text else f"{path}: {text}", hint)


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (what the command line prints)."""
    return " ".join(str(exc).split()) or type(exc).__name__
