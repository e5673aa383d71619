"""The console's Teleop folder: teaching by teleoperation from the browser. Its buttons are the
key map's presses (svip.teleop.keys: the arm, a move or a turn along each world axis, the fine
steps, open and close, wait, and a key script typed in), Save ends the episode (kept when the
task succeeded, svip.teleop.record) and Discard ends it unkept. The presses are carried out by
the teleoperation session on the thread that records (`drive`), not on the page's; after each
one the page shows the arms, the cloud, the perceived objects and grippers."""

from __future__ import annotations

import queue
from collections.abc import Callable

import viser

from svip.action_layout import ARMS
from svip.console.page import ConsolePage, _status_html
from svip.demos.record import perceived_objects
from svip.teleop.keys import AXES, KeyMap, parse_key_script
from svip.teleop.session import PressOutcome, TeleopSession
from svip.teleop.terminal import Aborted

SAVE, DISCARD = "save", "discard"
AXIS_NAMES = {"x": "roll", "y": "pitch", "z": "yaw"}
STATUS_KEY = "teleop"


class TeleopPanel:
    """The Teleop folder of a console page over the key map; `drive` is a TeleopRecorder's
    driver (svip.teleop.record.Driver)."""

    def __init__(self, page: ConsolePage, keys: KeyMap) -> None:
        self.page, self.keys = page, keys
        self.events: queue.Queue[str] = queue.Queue()
        gui = page.server.gui
        with gui.add_folder("Teleop", order=0):
            self._status = gui.add_html(_status_html(STATUS_KEY, "teleop: starting"))
            self.arm = gui.add_button_group("Arm", ARMS)
            self.arm.on_click(lambda e: self._press("arm", value=e.target.value))
            self.fine = gui.add_checkbox("Fine steps", False)
            for axis in AXES:
                self._axis_buttons("move", axis, f"Move {axis}", (f"-{axis}", f"+{axis}"))
            for axis in AXES:
                name = AXIS_NAMES[axis]
                self._axis_buttons("turn", axis, f"Turn {name}", (f"-{name}", f"+{name}"))
            self.gripper = gui.add_button_group("Gripper", ("open", "close"))
            self.gripper.on_click(lambda e: self._press("gripper", value=e.target.value))
            self.wait_button = gui.add_button("Wait", icon=viser.Icon.CLOCK)
            self.wait_button.on_click(lambda _e: self._press("wait"))
            self.script = gui.add_text("Keys", "")
            self.send_button = gui.add_button("Send keys", icon=viser.Icon.KEYBOARD)
            self.send_button.on_click(lambda _e: self._send_script())
            self.save_button = gui.add_button(
                "Save episode", color="green", icon=viser.Icon.DEVICE_FLOPPY
            )
            self.save_button.on_click(lambda _e: self.events.put(SAVE))
            self.discard_button = gui.add_button(
                "Discard episode", color="red", icon=viser.Icon.TRASH
            )
            self.discard_button.on_click(lambda _e: self.events.put(DISCARD))
        self.text = ""

    def _axis_buttons(self, kind: str, axis: str, label: str, options: tuple[str, str]) -> None:
        group = self.page.server.gui.add_button_group(label, options)
        group.on_click(
            lambda e: self._press(kind, axis=axis, sign=1.0 if e.target.value[0] == "+" else -1.0)
        )

    def _press(self, kind: str, axis: str = "", sign: float = 0.0, value: str = "") -> None:
        key = self.keys.key_for(kind, axis=axis, sign=sign, value=value)
        self.events.put(key.upper() if kind in ("move", "turn") and self.fine.value else key)

    def _send_script(self) -> None:
        try:
            presses = parse_key_script(str(self.script.value), self.keys, "Keys")
        except ValueError as exc:
            self.show(f"teleop: {exc}")
            return
        for key in presses:
            self.events.put(key)

    def show(self, text: str) -> None:
        self.text = text
        self._status.content = _status_html(STATUS_KEY, text)

    def drive(self, session: TeleopSession, seen: Callable[[], object]) -> None:
        """Carry out the page's presses until Save (or Aborted on Discard)."""
        presses = refused = 0
        self._show_cell(session, seen(), None, presses, refused)
        while True:
            event = self.events.get()
            if event == SAVE:
                return
            if event == DISCARD:
                raise Aborted("the operator discarded the episode")
            outcome = session.press(event)
            presses += 1
            refused += bool(outcome.refused)
            self._show_cell(session, seen(), outcome, presses, refused)

    def _show_cell(
        self, session: TeleopSession, seen, outcome: PressOutcome | None, presses: int, refused: int
    ) -> None:
        page, cell = self.page, session.cell
        page.show_joints(cell.qpos(), force=True)
        if seen is not None:
            page.show_cloud(seen.scene_cloud, seen.labels, force=True)
            page.show_objects(perceived_objects(seen))
            page.show_grippers({a: c for a, c in seen.gripper_centres.items() if c is not None})
        op = session.operator
        x, y, z = op.targets[op.arm].position
        line = (
            f"teleop: {op.arm} arm at ({x:.3f}, {y:.3f}, {z:.3f}), t {cell.time:.2f} s, "
            f"{presses} presses, {refused} refused"
        )
        if outcome is not None:
            line += f"; last: {outcome.what}" + (
                f", refused: {outcome.refused}" if outcome.refused else ""
            )
        self.show(line)
