"""Fast DDS shared-memory files left in /dev/shm by node processes that are gone.

Fast DDS's shared-memory transport keeps, per participant, a segment `fastrtps_<16 hex>` and,
per listening port, `fastrtps_port<N>` with its semaphore `sem.fastrtps_port<N>_mutex`. Each has
a lock file beside it (`<name>_el` or `<name>_sl`) that its owner keeps an flock on for as long
as it lives; a process that exits cleanly removes its files, one killed with SIGKILL cannot.

The rule for removing one: its lock file is held by no process (an flock can be taken on it),
so whatever opened the segment is gone; and the lock file is older than `min_age_s`, so that a
segment being created this instant (its lock file made, not yet locked) is never taken for a
dead one. Only lock files made at or after `since` are looked at: a supervisor clears what its
own graph's processes may have left, never an older run's files.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import time
from pathlib import Path

SHM_DIR = Path("/dev/shm")
# a segment's or a port's lock file: the name it locks, and whether it is a port
_LOCK = re.compile(r"^(?P<name>fastrtps_(?:[0-9a-z]{16}|port\d{1,5}))_(?:el|sl)$")


def _held(lock: Path) -> bool:
    """Whether some process holds an flock on `lock` (an open file of its own, even this one)."""
    try:
        fd = os.open(lock, os.O_RDONLY)
    except OSError:
        return True  # gone or unreadable: nothing to remove
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


def stale_files(since: float, shm_dir: Path = SHM_DIR, min_age_s: float = 1.0) -> list[Path]:
    """The files of segments and ports whose owner is gone (see the module docstring), lock
    files made at or after `since` (epoch seconds) and at least `min_age_s` ago."""
    try:
        entries = sorted(shm_dir.iterdir())
    except OSError:
        return []
    now = time.time()
    out: list[Path] = []
    for lock in entries:
        match = _LOCK.match(lock.name)
        if match is None:
            continue
        try:
            made = lock.stat().st_mtime
        except OSError:
            continue
        if made < since or now - made < min_age_s or _held(lock):
            continue
        name = match["name"]
        out.append(lock)
        for other in (shm_dir / name, shm_dir / f"sem.{name}_mutex"):
            if other.exists():
                out.append(other)
    return out


def remove_stale(since: float, shm_dir: Path = SHM_DIR, min_age_s: float = 1.0) -> list[str]:
    """Remove `stale_files(...)`; the names removed."""
    removed = []
    for path in stale_files(since, shm_dir, min_age_s):
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
            removed.append(path.name)
    return removed
