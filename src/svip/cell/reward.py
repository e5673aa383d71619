"""The cell tasks' rewards from contact pairs (ACT's rules, reimplemented), and each task's
success rule. A task names the reward of each skill it judges in config/tasks.yaml;
`rule_reward` builds one for a compiled model (REWARDS), `task_reward` the completing skill's.
A `TaskReward` offers `reward(pairs)` (0..4) and `succeeded(pairs, reward)`, the success rule
of one state; a rollout succeeds once a state does.

insertion: 0 nothing; 1 the left finger touches the socket and the right finger touches the
peg; 2 both of those and neither object touches the table; 3 the peg touches the socket while
neither object touches the table; 4 the peg touches the pin. Success: reward 4.

transfer (the handoff, ACT's Transfer Cube): 1 the right finger touches the cube; 2 that and
the cube is off the table; 3 the left finger touches the cube; 4 the left finger touches it and
it is off the table. Success: reward 4 while no geom of the right arm touches the cube (the
right gripper has let go: ACT's reward 4 holds already while both hold it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import mujoco

from svip.cell.cell_config import CellConfig, ContactNames
from svip.cell.tasks import SuccessRule, TaskSpec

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


def _touch_any(pairs: set[frozenset[int]], group: frozenset[int], other: int) -> bool:
    return any(frozenset((g, other)) in pairs for g in group)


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


class TaskReward(Protocol):
    """A task's reward and success rule on the contact pairs of one state."""

    def reward(self, pairs: set[frozenset[int]]) -> int: ...

    def succeeded(self, pairs: set[frozenset[int]], reward: int) -> bool: ...


@dataclass(frozen=True)
class InsertionReward:
    """The insertion's reward; success is reward 4."""

    ids: ContactIds

    @classmethod
    def from_model(
        cls, model: mujoco.MjModel, cfg: CellConfig, rule: SuccessRule
    ) -> InsertionReward:
        return cls(ContactIds.from_model(model, cfg.contacts))

    def reward(self, pairs: set[frozenset[int]]) -> int:
        return insertion_reward(pairs, self.ids)

    def succeeded(self, pairs: set[frozenset[int]], reward: int) -> bool:
        return reward >= MAX_REWARD


@dataclass(frozen=True)
class TransferReward:
    """The handoff's reward (the cube from the right gripper to the left, see the module
    docstring); geom ids of the cube, the table, ACT's finger of each arm, and every geom of
    the right arm (for its let-go)."""

    cube: int
    table: int
    left_finger: int
    right_finger: int
    right_arm: frozenset[int]

    @classmethod
    def from_model(
        cls, model: mujoco.MjModel, cfg: CellConfig, rule: SuccessRule
    ) -> TransferReward:
        # the object handed over is the rule's first (tasks.yaml)
        cube = cfg.objects[rule.objects[0]].only_geom()
        prefix = f"{cfg.arm_prefix['right']}/"
        right = frozenset(
            g for g in range(model.ngeom) if (model.geom(g).name or "").startswith(prefix)
        )
        return cls(
            cube=model.geom(cube).id,
            table=model.geom(cfg.contacts.table).id,
            left_finger=model.geom(cfg.contacts.left_finger).id,
            right_finger=model.geom(cfg.contacts.right_finger).id,
            right_arm=right,
        )

    def reward(self, pairs: set[frozenset[int]]) -> int:
        touch_right = frozenset((self.right_finger, self.cube)) in pairs
        touch_left = frozenset((self.left_finger, self.cube)) in pairs
        on_table = frozenset((self.cube, self.table)) in pairs
        reward = 0
        if touch_right:
            reward = 1
        if touch_right and not on_table:
            reward = 2
        if touch_left:
            reward = 3
        if touch_left and not on_table:
            reward = 4
        return reward

    def right_touches(self, pairs: set[frozenset[int]]) -> bool:
        """Whether any geom of the right arm touches the cube."""
        return _touch_any(pairs, self.right_arm, self.cube)

    def succeeded(self, pairs: set[frozenset[int]], reward: int) -> bool:
        return reward >= MAX_REWARD and not self.right_touches(pairs)


_RewardBuilder = Callable[[mujoco.MjModel, CellConfig, SuccessRule], TaskReward]
# tasks.yaml `reward:` -> its builder
REWARDS: dict[str, _RewardBuilder] = {
    "insertion": InsertionReward.from_model,
    "transfer": TransferReward.from_model,
}


def rule_reward(model: mujoco.MjModel, cfg: CellConfig, rule: SuccessRule) -> TaskReward:
    """The reward of one success rule for a compiled model of its task's scene; a ValueError
    names the known rewards."""
    if rule.reward not in REWARDS:
        raise ValueError(
            f"skill {rule.skill!r}: unknown reward {rule.reward!r} (known: {', '.join(REWARDS)})"
        )
    return REWARDS[rule.reward](model, cfg, rule)


def task_reward(model: mujoco.MjModel, cfg: CellConfig, task: TaskSpec) -> TaskReward:
    """The reward of the skill that completes `task`."""
    try:
        return rule_reward(model, cfg, task.rules[0])
    except ValueError as exc:
        raise ValueError(f"task {task.name!r}: {exc}") from None
