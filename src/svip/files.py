"""Files written so that a crash never leaves a half-written one behind: the content goes to a
temporary file in the target's folder, is flushed to disk, and then replaces the target in one
step (os.replace). Readers see the old file or the new one, never a part of either."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

# mkstemp makes files readable by their owner only; written files get the usual mode instead
# (read once, at import: os.umask can only be read by setting it)
_UMASK = os.umask(0o022)
os.umask(_UMASK)
_MODE = 0o666 & ~_UMASK


def write_atomic(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Run `write(tmp)` on a temporary path with the target's suffix (so that writers that pick
    a format from it, such as matplotlib, still do), then move it onto `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, _MODE)
        os.replace(tmp, path)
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
