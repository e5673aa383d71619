"""Recording a teleoperated episode as `svip demos` records a scripted one (svip.demos.record):
the same bag, its metadata naming the task and, in `extra`, that an operator drove it
(`"source": "teleop"`) and how many presses it took."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from svip.bags import EpisodeWriter, index_entry, read_index, write_index
from svip.bags.index import DatasetIndexError
from svip.cell.tasks import TaskSpec
from svip.demos.record import CellRecorder, StepRecorder
from svip.perception.labels import label_names
from svip.perception.settings import PerceptionConfig
from svip.teleop.session import PressOutcome, TeleopSession
from svip.teleop.settings import TeleopSettings

SOURCE = "teleop"
# what drives a session: given it (its latest perception through `seen()`), it presses keys
Driver = Callable[[TeleopSession, Callable[[], object]], None]


@dataclass(frozen=True)
class TeleopEpisode:
    """One teleoperated episode: its placement, whether the task succeeded (the simulator's
    verdict, as `svip demos` keeps only successful episodes), the bag (None when not kept),
    the presses and the refused ones."""

    setup: str
    seed: int
    success: bool
    path: Path | None
    presses: int
    refusals: tuple[PressOutcome, ...]
    steps: int
    seconds: float

    def describe(self, task: str) -> str:
        """One line: how it ended, whether it was kept, its presses and why any was refused."""
        refused = len(self.refusals)
        state = "ok" if self.success else f"failed (the {task} did not succeed)"
        kept = "recorded" if self.path is not None else "not recorded"
        line = (
            f"seed {self.seed}: {state}, {kept}; {self.presses} presses ({refused} refused), "
            f"{self.steps} steps, {self.seconds:.1f} s"
        )
        why = "; ".join(sorted({r.refused for r in self.refusals}))[:300]
        return line + (f"; refused: {why}" if refused else "")


def add_to_index(folder: Path, episode: TeleopEpisode | None = None) -> int:
    """Enter a kept episode (if given) in its dataset folder's index.json (as `svip demos`
    keeps its own, so `svip segment FOLDER` takes every bag); the number of successful
    episodes it lists."""
    try:
        entries = {e.seed: e for e in read_index(folder)}
    except DatasetIndexError:
        entries = {}
    if episode is not None and episode.path is not None:
        entries[episode.seed] = index_entry(episode.path)
        write_index(folder, sorted(entries.values(), key=lambda e: e.seed))
    return sum(1 for e in entries.values() if e.success)


class TeleopRecorder(CellRecorder):
    """Teleoperated episodes of one task (reject mode: a command past a limit moves
    nothing)."""

    def __init__(
        self,
        task: str | TaskSpec | None = None,
        settings: TeleopSettings | None = None,
        noise: bool = False,
        config: PerceptionConfig | None = None,
    ) -> None:
        super().__init__(noise=noise, config=config, task=task)
        self.settings = settings or TeleopSettings.load()

    def record(
        self,
        setup: str,
        seed: int,
        path: Path,
        drive: Driver | Iterable[str],
        keep_failed: bool = False,
    ) -> TeleopEpisode:
        """Reset the cell to (setup, seed) of the task's demonstrations' stream, let `drive`
        press keys (a callable, or the presses of a key script), hold still for the settle
        ticks, and keep the bag at `path` when the task succeeded (or `keep_failed`)."""
        started = time.perf_counter()
        writer = EpisodeWriter(
            path,
            setup=setup,
            seed=seed,
            label_names=label_names(self.cell.cfg.objects),
            extra={"task": self.cell.task.name, "source": SOURCE},
        )
        with writer:
            self.cell.reset(setup, seed, stream="demonstrations")
            recorder = StepRecorder(self.cell, self.camera(), writer, self.config, self.noise, seed)
            session = TeleopSession(self.cell, self.settings, on_step=recorder)
            if callable(drive):
                drive(session, lambda: recorder.seen)
            else:
                session.run(drive)
            session.settle()
            presses = session.presses
            writer.extra["presses"] = str(presses)
            success = self.cell.success
            writer.set_success(success)
            kept = success or keep_failed
            if not kept:
                writer.discard()
        return TeleopEpisode(
            setup=setup,
            seed=seed,
            success=success,
            path=path if kept else None,
            presses=presses,
            refusals=tuple(session.refusals),
            steps=session.steps,
            seconds=time.perf_counter() - started,
        )
