"""Fault benchmark, the part without ROS: which node is killed when, how a trial's outcome is
counted, and the report (`svip bench faults`; the graph side is svip_planner.fault_bench).

A node fault SIGKILLs one node of the graph while execute_plan runs: at the first step of the
kind the fault names (`primitive`: a motion primitive, `learned`: a learned skill, `any`) whose
index in its plan is at least a drawn one, a drawn delay into that step. Both are drawn from
the trial's seed and the node's name, so a trial is the same fault each time it is run.

Outcomes (the referee, the simulator's truth, judges success; the bench alone reads it):
- succeeded: execute_plan reached the goal and the referee agrees;
- failed_cleanly: an answer came in time that did not claim a success the referee grants
  (a failed result naming what went wrong, or the session's error that the planner's goal was
  lost with it);
- hung: no answer within `hang_after_s` of the fault, or the graph did not serve again after it.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from svip.config import ConfigError, checked_keys, config_loader, load_yaml, require
from svip.files import write_json_atomic
from svip.skills.operators import PRIMITIVES

DURING = ("primitive", "learned", "any")
OUTCOMES = ("succeeded", "failed_cleanly", "hung")
KINDS = ("node", "world", "all")


@dataclass(frozen=True)
class NodeFault:
    """Kill `node` during a step of kind `during`, `delay_s` (a range) into it, at the first such
    step with index at least one drawn from `first_step` (a range, inclusive)."""

    node: str
    during: str
    delay_s: tuple[float, float]
    first_step: tuple[int, int]


@dataclass(frozen=True)
class FaultSettings:
    setup: str
    perception: str
    hang_after_s: float
    serve_again_s: float
    nodes: tuple[NodeFault, ...]

    @classmethod
    @config_loader
    def load(cls, name: str = "faults.yaml") -> FaultSettings:
        raw = load_yaml(name)
        where = str(name)
        checked_keys(raw, {"setup", "perception", "hang_after_s", "serve_again_s", "node"},
                     where, "fault benchmark settings")  # fmt: skip
        entries = require(raw, "node", where)
        if not isinstance(entries, dict) or not entries:
            raise ConfigError(f"{where}: 'node' must map node names to their faults")
        nodes = []
        for node, entry in entries.items():
            here = f"{where}: node.{node}"
            entry = checked_keys(entry, {"during", "delay_s", "first_step"}, here, "a fault")
            during = require(entry, "during", here)
            if during not in DURING:
                raise ConfigError(f"{here}: during must be one of {DURING}, got {during!r}")
            delay = _pair(require(entry, "delay_s", here), float, f"{here}.delay_s")
            first = _pair(entry.get("first_step", [0, 0]), int, f"{here}.first_step")
            nodes.append(NodeFault(str(node), during, delay, first))
        try:
            return cls(
                setup=str(require(raw, "setup", where)),
                perception=str(require(raw, "perception", where)),
                hang_after_s=float(require(raw, "hang_after_s", where)),
                serve_again_s=float(require(raw, "serve_again_s", where)),
                nodes=tuple(nodes),
            )
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{where}: {exc}") from exc

    def fault(self, node: str) -> NodeFault:
        for fault in self.nodes:
            if fault.node == node:
                return fault
        raise ValueError(f"no fault for node {node!r} (have {[f.node for f in self.nodes]})")


def _pair(value, kind, where: str) -> tuple:
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(f"{where}: expected [low, high], got {value!r}")
    low, high = kind(value[0]), kind(value[1])
    if not 0 <= low <= high:
        raise ConfigError(f"{where}: expected 0 <= low <= high, got {value!r}")
    return low, high


def step_kind(label: str) -> str:
    """A step label as execute_plan's feedback carries it (`pick(left,socket)`, `insert`)."""
    return "primitive" if label.split("(", 1)[0] in PRIMITIVES else "learned"


@dataclass(frozen=True)
class Strike:
    """When a trial's fault strikes (see the module docstring)."""

    node: str
    during: str
    first_step: int
    delay_s: float

    @classmethod
    def draw(cls, fault: NodeFault, seed: int) -> Strike:
        rng = np.random.default_rng([int(seed), zlib.crc32(fault.node.encode())])
        first = int(rng.integers(fault.first_step[0], fault.first_step[1] + 1))
        delay = float(rng.uniform(*fault.delay_s))
        return cls(fault.node, fault.during, first, delay)

    def due(self, index: int, label: str) -> bool:
        """Whether the step starting (its index in its plan, its label) is the one to strike in."""
        if index < self.first_step:
            return False
        return self.during == "any" or step_kind(label) == self.during


@dataclass
class FaultTally:
    """One fault's counts over its trials (those in which it was injected)."""

    node: str
    trials: int = 0
    succeeded: int = 0
    failed_cleanly: int = 0
    hung: int = 0
    not_injected: int = 0  # trials that ended before the fault was due (not counted in trials)
    lines: list[str] = field(default_factory=list)

    def add(self, outcome: str) -> None:
        if outcome not in OUTCOMES:
            raise ValueError(f"outcome must be one of {OUTCOMES}, got {outcome!r}")
        self.trials += 1
        setattr(self, outcome, getattr(self, outcome) + 1)

    def entry(self) -> dict:
        return {
            "node": self.node,
            "trials": self.trials,
            "succeeded": self.succeeded,
            "failed_cleanly": self.failed_cleanly,
            "hung": self.hung,
        }

    def summary(self) -> str:
        rate = f"{100 * self.succeeded / self.trials:.0f} %" if self.trials else "-"
        skipped = f", {self.not_injected} not injected" if self.not_injected else ""
        return (
            f"{self.node:20s} trials {self.trials:3d}  succeeded {self.succeeded:3d} ({rate})  "
            f"failed cleanly {self.failed_cleanly:3d}  hung {self.hung:3d}{skipped}"
        )


def classify(answered: bool, claimed: bool, referee_success: bool) -> str:
    """A trial's outcome: answered in time or not; the robot's claim; the referee's verdict."""
    if not answered:
        return "hung"
    return "succeeded" if claimed and referee_success else "failed_cleanly"


def write_report(
    path: str | Path, kind: str, seed: int, setup: str, tallies, control: FaultTally | None = None
) -> Path:
    """The JSON report: one entry per fault (node, trials, succeeded, failed_cleanly, hung);
    `control`: the same counts of trials on the same seeds with no fault, beside them."""
    document = {
        "kind": kind,
        "setup": setup,
        "seed": int(seed),
        "faults": [t.entry() for t in tallies],
    }
    if control is not None:
        document["control"] = {k: v for k, v in control.entry().items() if k != "node"}
    return write_json_atomic(path, document, indent=2)
