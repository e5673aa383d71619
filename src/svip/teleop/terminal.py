"""The terminal UI of teleoperation: one key a press, read raw from the terminal, and after
each press a line saying which arm is driven, where its gripper target is, its opening, what
perception sees of the objects, and why a press was refused. Enter ends the episode (it is
kept when the task succeeded), Escape or Ctrl-C ends it without keeping it."""

from __future__ import annotations

import contextlib
import sys
import termios
import tty
from collections.abc import Callable, Iterator
from typing import TextIO

import numpy as np

from svip.action_layout import GRIPPER
from svip.teleop.session import PressOutcome, TeleopSession

END_KEYS = ("\r", "\n")
ABORT_KEYS = ("\x1b", "\x03")


class Aborted(Exception):
    """The operator ended the episode without keeping it."""


@contextlib.contextmanager
def raw_keys(stream: TextIO) -> Iterator[Callable[[], str]]:
    """A reader of single key presses from a terminal, restored on exit."""
    fd = stream.fileno()
    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd, termios.TCSANOW)  # keys typed ahead are kept
        yield lambda: stream.read(1)
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


def status_line(session: TeleopSession, seen: object, outcome: PressOutcome | None) -> str:
    """What the operator reads after a press."""
    op = session.operator
    target = op.targets[op.arm].position
    opening = session.cell.qpos()[GRIPPER[op.arm]]
    parts = [
        f"{op.arm:5s} target {np.array2string(target, precision=3)} opening {opening:.2f}",
        f"t {session.cell.time:5.2f} s",
    ]
    centres = getattr(seen, "object_centres", None) or {}
    for name, centre in centres.items():
        if centre is not None:
            parts.append(f"{name} seen at {np.array2string(np.asarray(centre), precision=3)}")
    if outcome is not None and outcome.refused:
        parts.append(f"refused {outcome.what}: {outcome.refused}")
    return " | ".join(parts)


def drive_from_terminal(
    session: TeleopSession, seen: Callable[[], object], stream: TextIO = sys.stdin
) -> None:
    """Presses from the terminal until Enter (or Aborted on Escape / Ctrl-C)."""
    keys = session.settings.keys
    print("keys:\n" + "\n".join(keys.help_lines()))
    print("Enter: end and keep the episode if it succeeded; Escape: end without keeping it")
    with raw_keys(stream) as read:
        print(status_line(session, seen(), None), flush=True)  # the keys are read from now
        while True:
            key = read()
            if key in END_KEYS:
                return
            if key in ABORT_KEYS or key == "":
                raise Aborted("the operator ended the episode")
            if key not in keys:
                print(f"{key!r} is no key (keys: {''.join(keys.actions)})", flush=True)
                continue
            outcome = session.press(key)
            print(status_line(session, seen(), outcome), flush=True)
