"""The teleoperation key map (config/teleop.yaml `keys`) and key scripts: what an operator
typed, as a file `svip teleop --keys FILE` replays.

A key script is text: `#` starts a comment to the end of the line; tokens are separated by
white space; a token is one key, or `KEY*N` for N presses of it (`w*12`). A move or turn
key's capital is the same press in the fine step.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from svip.action_layout import ARMS
from svip.config import ConfigError

AXES = ("x", "y", "z")
GRIPPER_COMMANDS = ("open", "close")
KINDS = ("move", "turn", "gripper", "arm", "wait")
_REPEAT = re.compile(r"^(?P<key>.)(?:\*(?P<count>\d+))?$", re.DOTALL)


@dataclass(frozen=True)
class KeyAction:
    """What one press does: `kind` move | turn (along / about world `axis`, `sign` +-1, the
    fine step when `fine`), gripper (`value` open | close), arm (`value` the arm selected),
    wait."""

    kind: str
    axis: str = ""
    sign: float = 0.0
    value: str = ""
    fine: bool = False

    def describe(self) -> str:
        if self.kind in ("move", "turn"):
            return f"{self.kind} {'+' if self.sign > 0 else '-'}{self.axis}" + (
                " (fine)" if self.fine else ""
            )
        return f"{self.kind} {self.value}".strip()


def _action(key: str, raw: Any, where: str) -> KeyAction:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{where}: key {key!r} must map to a mapping, got {raw!r}")
    kinds = [k for k in KINDS if k in raw]
    if len(kinds) != 1 or set(raw) - {*KINDS, "sign"}:
        raise ConfigError(f"{where}: key {key!r} must have exactly one of {KINDS}, got {raw}")
    kind = kinds[0]
    value = raw[kind]
    if kind in ("move", "turn"):
        sign = raw.get("sign")
        if value not in AXES or sign not in (1, -1):
            raise ConfigError(
                f"{where}: key {key!r}: {kind} takes an axis of {AXES} and sign 1 or -1, got "
                f"{value!r}, {sign!r}"
            )
        if not (key.isalpha() and key.islower()):
            raise ConfigError(f"{where}: {kind} key {key!r} must be a lower-case letter")
        return KeyAction(kind, axis=value, sign=float(sign))
    if kind == "gripper" and value not in GRIPPER_COMMANDS:
        raise ConfigError(f"{where}: key {key!r}: gripper takes one of {GRIPPER_COMMANDS}")
    if kind == "arm" and value not in ARMS:
        raise ConfigError(f"{where}: key {key!r}: arm takes one of {ARMS}, got {value!r}")
    if kind == "wait" and value is not True:
        raise ConfigError(f"{where}: key {key!r}: wait takes true")
    return KeyAction(kind, value="" if kind == "wait" else str(value))


class KeyMap:
    """Key -> KeyAction, the capitals of move and turn keys being their fine steps."""

    def __init__(self, raw: Any, where: str) -> None:
        if not isinstance(raw, Mapping) or not raw:
            raise ConfigError(f"{where}: keys must be a non-empty mapping")
        actions: dict[str, KeyAction] = {}
        for key, spec in raw.items():
            key = str(key)
            if len(key) != 1 or key.isspace() or key in "#*":
                raise ConfigError(
                    f"{where}: a key is one printable character (not # or *), got {key!r}"
                )
            actions[key] = _action(key, spec, where)
        for key, action in list(actions.items()):
            if action.kind in ("move", "turn"):
                if key.upper() in actions:
                    raise ConfigError(f"{where}: {key.upper()!r} is {key!r}'s fine step")
                actions[key.upper()] = KeyAction(action.kind, action.axis, action.sign, fine=True)
        self.actions: dict[str, KeyAction] = actions

    def __contains__(self, key: str) -> bool:
        return key in self.actions

    def __getitem__(self, key: str) -> KeyAction:
        try:
            return self.actions[key]
        except KeyError:
            raise ValueError(f"unknown key {key!r} (keys: {''.join(self.actions)})") from None

    def key_for(self, kind: str, axis: str = "", sign: float = 0.0, value: str = "") -> str:
        """The (coarse) key of an action; a ValueError when the map has none."""
        for key, a in self.actions.items():
            same = a.kind == kind and a.axis == axis and a.sign == sign and a.value == value
            if same and not a.fine:
                return key
        raise ValueError(f"the key map has no key for {kind} {axis}{value} {sign:+g}")

    def help_lines(self) -> list[str]:
        return [f"  {k}  {a.describe()}" for k, a in self.actions.items() if not a.fine] + [
            "  a move or turn key's capital: the same in the fine step"
        ]


def parse_key_script(text: str, keys: KeyMap, where: str = "key script") -> list[str]:
    """The presses of a key script, in order; a ValueError names the line and the token of a
    bad one."""
    presses: list[str] = []
    for number, line in enumerate(text.splitlines(), 1):
        for token in line.split("#", 1)[0].split():
            match = _REPEAT.match(token)
            if match is None:
                raise ValueError(f"{where} line {number}: {token!r} is not KEY or KEY*N")
            key, count = match["key"], int(match["count"] or 1)
            if key not in keys:
                raise ValueError(f"{where} line {number}: {key!r} is not a key of the key map")
            if count < 1:
                raise ValueError(f"{where} line {number}: {token!r}: N must be >= 1")
            presses += [key] * count
    return presses


def format_key_script(presses: Iterable[str], comments: Iterable[str] = ()) -> str:
    """Presses as a key script (runs of one key as KEY*N, one line per run), after comment
    lines."""
    lines = [f"# {c}" for c in comments]
    run_key, run = "", 0
    for key in [*presses, ""]:
        if key == run_key:
            run += 1
            continue
        if run:
            lines.append(run_key if run == 1 else f"{run_key}*{run}")
        run_key, run = key, 1
    return "\n".join(lines) + "\n"
