"""The simulated cell's state on disk, so that a bridge restarted after its death goes on from
where its predecessor left the cell instead of its setup's start state (no jump of the arms).

On the real cell the arms physically stay where they are when their driver dies; the restored
simulation stands in for that. The file holds the simulator's truth (object poses, the success
latches, the referee's obstacle contacts): only the bridge reads it, nothing that acts.

One file, `cell_state.json`, in the bridge's state folder: the episode (task, setup, seed, its
token and how often it was restored), MuJoCo's integration state (time, qpos, qvel, act, warm
start, ctrl, ...), the step counter and the last applied command, the wall time it was written.

Writing: the bridge writes it after every reset (flushed to disk at once) and every few control
steps while it steps. Each write goes to a temporary file that then replaces the last one in one
step (os.replace): a bridge killed mid-write leaves the previous state whole. Flushing every such
write to disk (fsync) took 29 ms on the project's 2-core machine at load 7 against 0.7 ms for
the write alone, in the bridge's only thread: the frequent writes are flushed by a thread of
their own at most every `sync_s` (a process's death loses nothing written; a power loss, what
was written since the last flush).
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from svip.files import (
    FileError,
    checked_document,
    read_json,
    stale_temporaries,
    write_text_atomic,
)

FORMAT = "svip-bridge-state/1"
FILE_NAME = "cell_state.json"
_KEYS = {"format", "task", "setup", "seed", "episode", "life", "time", "physics", "record",
         "contacts", "written_at"}  # fmt: skip
# the scalar entries and their types
_SCALARS = {"task": str, "setup": str, "seed": int, "episode": str, "life": int, "time": float}
_RECORD_KEYS = {"control_steps", "command", "max_reward", "done", "streak"}


@dataclass(frozen=True)
class BridgeState:
    """One saved state of the cell (see the module docstring). `life`: how often the episode
    was restored (0: the bridge that reset it wrote it)."""

    task: str
    setup: str
    seed: int
    episode: str
    life: int
    time: float
    physics: np.ndarray
    record: dict
    contacts: dict[str, float] = field(default_factory=dict)
    written_at: float = 0.0  # wall clock (time.time())

    @property
    def control_steps(self) -> int:
        return int(self.record["control_steps"])

    def document(self) -> dict:
        return {
            "format": FORMAT,
            "task": self.task,
            "setup": self.setup,
            "seed": self.seed,
            "episode": self.episode,
            "life": self.life,
            "time": self.time,
            "physics": np.asarray(self.physics, dtype=np.float64).tolist(),
            "record": self.record,
            "contacts": self.contacts,
            "written_at": self.written_at,
        }

    @classmethod
    def parse(cls, doc: object, path: Path) -> BridgeState:
        """A state from its JSON document; FileError naming the file and what is wrong."""
        doc = checked_document(doc, path, FORMAT, _KEYS, "a bridge state")
        record = doc["record"]
        if not isinstance(record, dict) or _RECORD_KEYS - set(record):
            raise FileError(f"{path}: a bridge state without {sorted(_RECORD_KEYS)} in its record")
        try:
            physics = np.asarray(doc["physics"], dtype=np.float64)
            state = cls(
                **{key: kind(doc[key]) for key, kind in _SCALARS.items()},
                physics=physics,
                record=dict(record),
                contacts={str(k): float(v) for k, v in dict(doc["contacts"]).items()},
                written_at=float(doc["written_at"]),
            )
        except (TypeError, ValueError) as exc:
            raise FileError(f"{path}: a bridge state with a bad value ({exc})") from exc
        if physics.ndim != 1 or not np.all(np.isfinite(physics)) or not math.isfinite(state.time):
            raise FileError(f"{path}: a bridge state whose physics is not finite numbers")
        return state


class StateFile:
    """The bridge's state file in `folder` (see the module docstring for how it is written)."""

    def __init__(self, folder: str | Path, sync_s: float = 1.0) -> None:
        self.folder = Path(folder)
        self.path = self.folder / FILE_NAME
        self.sync_s = float(sync_s)
        self._tmp = self.folder / f".{FILE_NAME}.{os.getpid()}-w.tmp.json"  # svip.files' form
        self._dirty = threading.Event()
        self._closed = threading.Event()
        self._synced_at = 0.0
        self._syncer: threading.Thread | None = None

    def read(self) -> BridgeState | None:
        """The saved state, None when there is none; FileError when it cannot be used."""
        if not self.path.exists():
            return None
        return BridgeState.parse(read_json(self.path, "a bridge state"), self.path)

    def write(self, state: BridgeState, sync: bool = False) -> None:
        """Replace the saved state by `state` in one step; `sync`: flushed to disk before this
        returns (else by the flushing thread within `sync_s`)."""
        text = _dumps(state)
        if sync:
            write_text_atomic(self.path, text)  # flushed, dead writers' leftovers removed
            self._synced_at = time.monotonic()
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        with self._tmp.open("w") as out:
            out.write(text)
        os.replace(self._tmp, self.path)
        self._dirty.set()
        if self._syncer is None:
            self._syncer = threading.Thread(target=self._sync_loop, daemon=True)
            self._syncer.start()

    def _sync_loop(self) -> None:
        while not self._closed.is_set():
            self._dirty.wait()
            if self._closed.is_set():
                return
            wait = self.sync_s - (time.monotonic() - self._synced_at)
            if wait > 0 and self._closed.wait(wait):
                return
            self._dirty.clear()
            self.flush()

    def flush(self) -> None:
        """Flush the state file and its folder (the rename) to disk."""
        for target in (self.path, self.folder):
            try:
                fd = os.open(target, os.O_RDONLY)
            except FileNotFoundError:
                continue
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        self._synced_at = time.monotonic()

    def close(self) -> None:
        self._closed.set()
        self._dirty.set()
        if self._syncer is not None:
            self._syncer.join(timeout=5.0)
        self.flush()

    def leftovers(self) -> list[Path]:
        """Temporary files of writers that died mid-write (svip.files.stale_temporaries)."""
        return stale_temporaries(self.path)


def _dumps(state: BridgeState) -> str:
    return json.dumps(state.document()) + "\n"


def unusable(state: BridgeState, task: str, max_age_s: float, now: float | None = None) -> str:
    """Why a saved state must not be restored by a bridge of `task` (another task's, or older
    than `max_age_s` wall seconds: the cell may have been changed since), '' when it may be."""
    if state.task != task:
        return f"it is of task {state.task!r}, this bridge runs {task!r}"
    age = (time.time() if now is None else now) - state.written_at
    if age > max_age_s:
        return f"it was written {age:.0f} s ago (more than {max_age_s:g} s)"
    return ""


__all__ = ["FILE_NAME", "BridgeState", "StateFile", "unusable"]
