"""The rosbags typestore used for demonstration bags: ROS 2 Jazzy plus the project's svip_msgs.

The svip_msgs definitions are read at run time from the repository's `svip_msgs/msg/*.msg`
files, so they are never duplicated here.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

import svip.config

SVIP_MSGS_PACKAGE = "svip_msgs"


def svip_msgs_dir() -> Path:
    """The repository's svip_msgs package folder."""
    return Path(svip.config.__file__).resolve().parents[2] / SVIP_MSGS_PACKAGE


def svip_msg_types(msg_dir: Path | None = None) -> dict:
    """Parsed definitions of every `.msg` file of svip_msgs, keyed `svip_msgs/msg/<Name>`."""
    folder = msg_dir if msg_dir is not None else svip_msgs_dir() / "msg"
    files = sorted(folder.glob("*.msg"))
    if not files:
        raise FileNotFoundError(f"no svip_msgs .msg files found in {folder}")
    types: dict = {}
    for path in files:
        types.update(get_types_from_msg(path.read_text(), f"{SVIP_MSGS_PACKAGE}/msg/{path.stem}"))
    return types


@cache
def bag_typestore() -> Typestore:
    """A ROS 2 Jazzy typestore with all svip_msgs messages registered (built once)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(svip_msg_types())
    return store
