"""A teleoperation session on the cell: each press planned by the operator (svip.teleop.
operator) and carried out tick by tick through `Cell.step`, the one check of every command's
joint and velocity limits (a rejected tick ends the press there, the arms holding the last
applied command). Time passes only while a press runs: an operator who stops to look adds no
idle steps to the episode."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from svip.cell.env import Cell, CommandRejected
from svip.demos.scripted import StepHook
from svip.teleop.operator import TeleopOperator
from svip.teleop.settings import TeleopSettings


@dataclass(frozen=True)
class PressOutcome:
    """What became of a press: the ticks it ran and, when it was refused or stopped, why."""

    key: str
    what: str
    ticks: int
    refused: str = ""


class TeleopSession:
    """Presses onto a cell already reset to its placement; `on_step(step, command, reward)`
    after every control step (a recorder)."""

    def __init__(
        self,
        cell: Cell,
        settings: TeleopSettings,
        on_step: StepHook | None = None,
        arm: str = "right",
    ) -> None:
        self.cell, self.settings, self.on_step = cell, settings, on_step
        self.operator = TeleopOperator(cell.command, settings, arm)
        self.steps = 0
        self.presses = 0
        self.refusals: list[PressOutcome] = []

    def press(self, key: str) -> PressOutcome:
        """Plan and carry out one press (a ValueError for a key the map lacks)."""
        planned = self.operator.plan(key)
        self.presses += 1
        what = planned.action.describe()
        if planned.refused:
            outcome = PressOutcome(key, what, 0, planned.refused)
            self.refusals.append(outcome)
            return outcome
        ticks = 0
        for command in planned.commands:
            try:
                self._step(command)
            except CommandRejected as exc:
                # the cell moved nothing for this tick: the targets become where it is commanded
                self.operator.sync(self.cell.command)
                outcome = PressOutcome(key, what, ticks, f"the cell rejected it: {exc}")
                self.refusals.append(outcome)
                return outcome
            ticks += 1
        self.operator.applied(planned)
        return PressOutcome(key, what, ticks)

    def run(self, presses: Iterable[str]) -> list[PressOutcome]:
        return [self.press(key) for key in presses]

    def settle(self) -> None:
        """Hold the last command for the settings' settle_ticks."""
        for _ in range(self.settings.settle_ticks):
            self._step(self.cell.command)

    def _step(self, command: np.ndarray) -> None:
        reward = self.cell.step(command)
        self.steps += 1
        if self.on_step is not None:
            self.on_step(self.steps, command, int(reward))
