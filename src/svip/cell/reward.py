"""The insertion reward from contact pairs (ACT's InsertionTask rules, reimplemented).

0: nothing; 1: the left finger touches the socket and the right finger touches the peg;
2: both of those and neither object touches the table; 3: the peg touches the socket while
neither object touches the table; 4: the peg touches the pin. Success = reward 4 reached.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from svip.cell.cell_config import ContactNames

MAX_REWARD = 4


@dataclass(frozen=True)
class ContactIds:
    """Geom ids of the names the reward looks at."""

    table: int
    peg: int
    pin: int
    socket: frozenset[int]
    left_finger: int
    right_finger: int

    @classmethod
    def from_model(cls, model: mujoco.MjModel, names: ContactNames) -> ContactIds:
        return cls(
            table=model.geom(names.table).id,
            peg=model.geom(names.peg).id,
            pin=model.geom(names.pin).id,
            socket=frozenset(model.geom(g).id for g in names.socket),
            left_finger=model.geom(names.left_finger).id,
            right_finger=model.geom(names.right_finger).id,
        )


def contact_pairs(data: mujoco.MjData) -> set[frozenset[int]]:
    """The unordered geom-id pairs in contact now."""
    n = data.ncon
    g1 = data.contact.geom1[:n]
    g2 = data.contact.geom2[:n]
    return {frozenset((int(a), int(b))) for a, b in zip(g1, g2, strict=True)}


def _touch(pairs: set[frozenset[int]], a: int, group: frozenset[int] | int) -> bool:
    others = group if isinstance(group, frozenset) else (group,)
    return any(frozenset((a, b)) in pairs for b in others)


def insertion_reward(pairs: set[frozenset[int]], ids: ContactIds) -> int:
    """The reward 0..4 of a set of contact pairs."""
    touch_left = _touch(pairs, ids.left_finger, ids.socket)
    touch_right = _touch(pairs, ids.right_finger, ids.peg)
    peg_on_table = _touch(pairs, ids.peg, ids.table)
    socket_on_table = any(_touch(pairs, s, ids.table) for s in ids.socket)
    lifted = not peg_on_table and not socket_on_table
    reward = 0
    if touch_left and touch_right:
        reward = 1
    if touch_left and touch_right and lifted:
        reward = 2
    if _touch(pairs, ids.peg, ids.socket) and lifted:
        reward = 3
    if _touch(pairs, ids.peg, ids.pin):
        reward = 4
    return reward
