"""The scene graph monitor's held account on disk, so that a monitor restarted after its death
goes on holding what its predecessor held instead of reading a held object as free.

Why: a held account is fixed at the pick, from the object's resting views before the gripper
came near (svip.scene_graph.held_account); a monitor that starts while an object is held has
no such views and cannot fix it again. A restarted monitor without it reported the insertion's
effect unseen in every node-fault trial killed after a pick.

What: the account's grasps (object -> arm, the gripper's pose in the object's frame, the box
seen at rest), the objects seen fallen while grasped, and the resting views it keeps, with the
cell's episode token (the bridge's, without its restoration count: a restored bridge goes on
with the same episode) and the wall time it was written. One file, `held_account.json`, in the
monitor's state folder. A saved account is restored only into the episode it was written in:
a new episode or a reset starts without one.

Writing: when what the account stands for changes (`HeldAccount.revision`), not at a rate;
each write goes to a temporary file that then replaces the last one in one step and is flushed
(svip.files.write_json_atomic): a monitor killed mid-write leaves the previous account whole.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from svip.files import FileError, JsonStateFile, checked_document, finite_numbers, floats

FORMAT = "svip-held-account/1"
FILE_NAME = "held_account.json"
_KEYS = {"format", "episode", "grasps", "fallen", "rest", "written_at"}

RestView = tuple[np.ndarray, float, np.ndarray]  # centre (3,), yaw, half extents (3,)


@dataclass(frozen=True)
class AccountState:
    """What a held account needs to go on (HeldAccount.state / restore)."""

    # object -> (arm, the gripper's pose (7,) in the object's frame, the box seen at rest (3,))
    grasps: dict[str, tuple[str, np.ndarray, np.ndarray]] = field(default_factory=dict)
    fallen: frozenset[str] = frozenset()
    rest: dict[str, tuple[RestView, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class SavedAccount:
    episode: str
    state: AccountState
    written_at: float


def document(state: AccountState, episode: str, written_at: float | None = None) -> dict:
    return {
        "format": FORMAT,
        "episode": episode,
        "grasps": {
            name: {"arm": arm, "grasp": floats(grasp), "half": floats(half)}
            for name, (arm, grasp, half) in state.grasps.items()
        },
        "fallen": sorted(state.fallen),
        "rest": {
            name: [[*floats(c), float(yaw), *floats(h)] for c, yaw, h in views]
            for name, views in state.rest.items()
        },
        "written_at": time.time() if written_at is None else float(written_at),
    }


def parse(doc: object, path: Path) -> SavedAccount:
    """A saved account from its JSON document; FileError naming the file and what is wrong."""
    doc = checked_document(doc, path, FORMAT, _KEYS, "a held account", episode=True)
    try:
        episode = doc["episode"]
        grasps = {
            str(name): (_arm(g["arm"]), _finite(g["grasp"], 7, "grasp"), _finite(g["half"], 3))
            for name, g in dict(doc["grasps"]).items()
        }
        fallen = frozenset(str(n) for n in doc["fallen"])
        rest = {
            str(name): tuple(_view(v) for v in views) for name, views in dict(doc["rest"]).items()
        }
        written_at = float(doc["written_at"])
    except (TypeError, ValueError, KeyError, AttributeError) as exc:
        raise FileError(f"{path}: a held account with a bad value ({exc!r})") from exc
    return SavedAccount(episode, AccountState(grasps, fallen, rest), written_at)


class HeldAccountFile(JsonStateFile):
    """The monitor's held account file in `folder` (see the module docstring): `read()` the
    SavedAccount or None, `write(state, episode)`."""

    def __init__(self, folder: str | Path) -> None:
        super().__init__(folder, FILE_NAME, "a held account", parse)

    def write(self, state: AccountState, episode: str) -> None:
        self.write_document(document(state, episode))


def unusable(saved: SavedAccount, episode: str) -> str:
    """Why a saved account must not be restored into `episode` (the cell's token without its
    restoration count), '' when it may be."""
    if saved.episode != episode:
        return f"it is of episode {saved.episode[:8]}, the cell runs {episode[:8]}"
    return ""


def _finite(values: object, size: int, what: str = "half extents") -> np.ndarray:
    out = finite_numbers(values, size, what)
    if what == "grasp" and not math.isclose(float(np.linalg.norm(out[3:])), 1.0, abs_tol=1e-3):
        raise ValueError(f"grasp: its quaternion is not a unit one: {values!r}")
    return out


def _arm(value: object) -> str:
    if not isinstance(value, str) or not value:
        raise ValueError(f"arm: expected a name, got {value!r}")
    return value


def _view(values: object) -> RestView:
    view = _finite(values, 7, "resting view")
    return view[:3], float(view[3]), view[4:]


__all__ = [
    "FILE_NAME",
    "AccountState",
    "HeldAccountFile",
    "SavedAccount",
    "document",
    "parse",
    "unusable",
]
