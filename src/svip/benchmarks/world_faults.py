"""`svip bench faults --kind world`: SViP's in-process trials (`svip eval`'s: the simulated cell
lock-stepped in this process, learned switching conditions, the fault settings' setup and
perception), each with one world fault (svip.benchmarks.faults: which and when) injected by the
simulated cell (svip.cell.world_faults). When it strikes is read from the executive's event
log as the node faults' is from execute_plan's feedback (the step starting, its index in its
plan); the executive is told nothing. The referee judges each trial; the trial's line says
what the cell did and what the executive saw and did about it.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field

from svip.benchmarks.faults import (
    FaultSettings,
    FaultTally,
    Strike,
    WorldFault,
    classify,
    step_action,
    step_arguments,
)
from svip.cell.bridge import CellBridge
from svip.cell.world_faults import Relocation, TableArea, WorldFaults

PLAN = "plan ("  # the executive's event for a plan: "plan (T s): step step ..."
EXECUTING = "executing "  # ... and for a step starting: "executing LABEL"
# the executive's events that say what it noticed and did (shown in a faulted trial's line)
NOTICED = (
    "step failed",
    "replanning",
    "no camera frame",
    "the arms stood still",
    "the cell holds",
    "the cell takes",
    "closed on nothing",
    "taken as perceived",
    "not seen",
    "planning failed",
    "policy ",
)


@dataclass
class Injection:
    """One trial's world fault: the executive's events heard, the fault scheduled in the
    cell at the step it strikes in (`where`), what the cell then did (`applied`)."""

    strike: Strike
    area: TableArea
    bridge: CellBridge
    faults: WorldFaults = field(default_factory=WorldFaults)
    skeleton: list[str] = field(default_factory=list)
    index: int = -1
    where: str = ""
    events: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.bridge.faults = self.faults

    @property
    def applied(self) -> list[str]:
        return self.faults.log

    def hear(self, text: str) -> None:
        self.events.append(text)
        if text.startswith(PLAN):
            self.skeleton = text.partition("): ")[2].split()
            self.index = -1
        elif text.startswith(EXECUTING):
            self.index += 1
            if not self.where and self.strike.due(self.index, text[len(EXECUTING) :]):
                self._schedule(text[len(EXECUTING) :])

    def _schedule(self, label: str) -> None:
        s, now = self.strike, self.bridge.cell.time
        at = now + s.delay_s
        if s.node == "knocked_out":
            arm, obj = step_arguments(label)
            self.faults.relocate(
                Relocation(obj, at, s.offset_m, s.heading, s.turn, self.area, from_gripper=arm)
            )
        elif s.node == "moved_after_planning":
            later = [
                step_arguments(x)[1]
                for x in self.skeleton[self.index + 1 :]
                if step_action(x) == "pick"
            ]
            if not later:  # nothing left to pick: the fault waits for a later step
                return
            self.faults.relocate(Relocation(later[0], at, s.offset_m, s.heading, s.turn, self.area))
        elif s.node == "frames_lost":
            self.faults.lose_frames(at, s.lasting_s)
        elif s.node == "policy_stall":
            self.faults.stall(at, s.lasting_s)
        else:
            raise ValueError(f"unknown world fault {s.node!r}")
        self.where = f"step {self.index + 1}/{len(self.skeleton)} {label} +{s.delay_s:.2f} s"

    def injected(self) -> bool:
        """Whether the cell did what the fault says (not: it ended before it was due, or found
        nothing to knock or no spot to set down)."""
        return any(not line.endswith(("not knocked", "not moved")) for line in self.applied)

    def noticed(self) -> list[str]:
        return [e for e in self.events if any(k in e for k in NOTICED)]


class WorldFaultBench:
    """The in-process SViP agent of `svip eval` (one, its models loaded once), each trial with
    one world fault scheduled through the agent's `inject` hook."""

    def __init__(self, settings: FaultSettings, verbose: bool = False) -> None:
        from svip.commands.eval_skill import add_arguments
        from svip.commands.eval_svip import build_agent

        self.settings = settings
        parser = argparse.ArgumentParser()
        add_arguments(parser)
        argv = ["--setup", settings.setup, "--perception", settings.perception]
        args = parser.parse_args(argv + (["--verbose"] if verbose else []))
        self.agent = build_agent(args)
        self.injection: Injection | None = None
        self.fault: WorldFault | None = None
        self.agent.inject = self._inject

    def _inject(self, bridge: CellBridge, seed: int):
        strike = Strike.draw(self.fault, seed)
        self.injection = Injection(strike, self.settings.area, bridge)
        return self.injection.hear

    def trial(self, fault: WorldFault, seed: int) -> tuple[str | None, str]:
        """(outcome, or None when the fault was not injected; the trial's line)."""
        from svip.evaluation.harness import run_one

        self.fault = fault
        started = time.monotonic()
        record = run_one(self.agent, self.settings.setup, seed, self.agent.referee.planning_limit_s)
        wall = time.monotonic() - started
        injection = self.injection
        applied = "; ".join(injection.applied) or "nothing"
        if not injection.injected():
            verdict = "ok" if record.success else "FAIL"
            return None, f"not injected ({applied}): {verdict} {record.message}"
        outcome = classify(wall <= self.settings.hang_after_s, bool(record.agent_verdict),
                           record.success)  # fmt: skip
        if record.agent_verdict and not record.success:
            record.message += " [claimed; the referee denies it]"
        line = (
            f"{injection.where}: {applied} | {outcome}, {record.replans} replans, "
            f"{record.sim_time:.1f} s simulated, {wall:.0f} s wall: {record.message}"
        )
        noticed = injection.noticed()
        if noticed:
            line += f" | the executive: {' / '.join(noticed)}"
        return outcome, line

    def run(self, faults: list[WorldFault], trials: int, seed: int) -> list[FaultTally]:
        """Per fault `trials` trials with the fault injected, on seeds from `seed` (a trial in
        which it was not injected takes the next seed, up to twice as many)."""
        tallies = []
        for fault in faults:
            tally = FaultTally(fault.name, kind="world")
            tallies.append(tally)
            print(f"{fault.name}: {trials} trials, seeds from {seed}", flush=True)
            k = 0
            while tally.trials < trials and k < 2 * trials:
                trial_seed = seed + k
                k += 1
                outcome, line = self.trial(fault, trial_seed)
                if outcome is None:
                    tally.not_injected += 1
                else:
                    tally.add(outcome)
                print(f"  [{fault.name} seed {trial_seed}] {line}", flush=True)
                tally.lines.append(line)
            print(tally.summary(), flush=True)
        return tallies


def run(trials: int, seed: int, names: list[str] | None = None, verbose: bool = False):
    """The world faults' tallies (all of faults.yaml's `world:`, or those named)."""
    settings = FaultSettings.load()
    faults = [settings.world_fault(n) for n in names] if names else list(settings.world)
    if not faults:
        raise ValueError("faults.yaml has no world faults (its `world:` section)")
    print(
        f"world faults: setup {settings.setup}, perception {settings.perception}, in process, "
        f"{', '.join(f.name for f in faults)}, {trials} trials each from seed {seed}",
        flush=True,
    )
    bench = WorldFaultBench(settings, verbose)
    return bench.run(faults, trials, seed)


def main(
    trials: int,
    seed: int,
    json_path: str | None,
    names: list[str] | None = None,
    verbose: bool = False,
) -> int:
    """`svip bench faults --kind world`: the tallies printed, and with `json_path` the report."""
    from svip.benchmarks.faults import write_report

    tallies = run(trials, seed, names, verbose)
    print_tallies(tallies)
    if json_path:
        settings = FaultSettings.load()
        print(f"wrote {write_report(json_path, 'world', seed, settings.setup, tallies)}")
    return 0


def print_tallies(tallies: list[FaultTally]) -> None:
    print("world faults (injected by the simulated cell, in process):")
    for tally in tallies:
        print(f"  {tally.summary()}")
