"""Fault benchmark, the part without ROS: which node is killed when, which world fault strikes
when, how a trial's outcome is counted, and the report (`svip bench faults`; the graph side is
svip_planner.fault_bench, the world faults' trials svip.benchmarks.world_faults).

A node fault SIGKILLs one node of the graph while execute_plan runs: at the first step of the
kind the fault names (`primitive`: a motion primitive, `learned`: a learned skill, `any`) whose
index in its plan is at least a drawn one, a drawn delay into that step. Both are drawn from
the trial's seed and the node's name, so a trial is the same fault each time it is run.

A world fault (svip.cell.world_faults, injected by the simulated cell) strikes the same way,
at a step of its kind (`during`: as above, or a primitive's name: `transfer`, `transit`):
- knocked_out: the object the transfer carries is set down on the table, `offset_m` (drawn)
  from below the gripper in a drawn direction, turned by `turn_deg` (drawn);
- moved_after_planning: the object the plan picks next after the step is set down `offset_m`
  from where it rests, turned by `turn_deg`;
- frames_lost: the camera delivers no frame for `lasting_s` (drawn);
- policy_stall: the cell holds the action stream still for `lasting_s` (drawn).
Spots to set an object down lie in `world.area` and keep its clearance from the other objects.

Outcomes (the referee, the simulator's truth, judges success; the bench alone reads it):
- succeeded: execute_plan reached the goal and the referee agrees;
- failed_cleanly: an answer came in time that did not claim a success the referee grants
  (a failed result naming what went wrong, or the session's error that the planner's goal was
  lost with it);
- hung: no answer within `hang_after_s` of the fault, or the graph did not serve again after it.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from svip.cell.world_faults import TableArea
from svip.config import ConfigError, checked_keys, config_loader, load_yaml, require
from svip.files import write_json_atomic
from svip.skills.operators import PRIMITIVES

DURING = ("primitive", "learned", "any")
OUTCOMES = ("succeeded", "failed_cleanly", "hung")
KINDS = ("node", "world", "all")
# world faults -> the keys of their entries besides during, first_step and delay_s
WORLD_FAULTS = {
    "knocked_out": ("offset_m", "turn_deg"),
    "moved_after_planning": ("offset_m", "turn_deg"),
    "frames_lost": ("lasting_s",),
    "policy_stall": ("lasting_s",),
}


@dataclass(frozen=True)
class NodeFault:
    """Kill `node` during a step of kind `during`, `delay_s` (a range) into it, at the first such
    step with index at least one drawn from `first_step` (a range, inclusive)."""

    node: str
    during: str
    delay_s: tuple[float, float]
    first_step: tuple[int, int]


@dataclass(frozen=True)
class WorldFault:
    """A world fault (`name`, one of WORLD_FAULTS) striking `delay_s` into a step of kind
    `during` (DURING or a primitive's name) with index at least one drawn from `first_step`;
    its size: `offset_m`, `turn_deg` (an object set down elsewhere), `lasting_s` (frames
    lost, a stall); ranges [low, high], (0, 0) where the fault has none."""

    name: str
    during: str
    delay_s: tuple[float, float]
    first_step: tuple[int, int]
    offset_m: tuple[float, float] = (0.0, 0.0)
    turn_deg: tuple[float, float] = (0.0, 0.0)
    lasting_s: tuple[float, float] = (0.0, 0.0)

    @property
    def node(self) -> str:  # a strike's name (Strike.draw)
        return self.name


@dataclass(frozen=True)
class FaultSettings:
    setup: str
    perception: str
    hang_after_s: float
    serve_again_s: float
    nodes: tuple[NodeFault, ...]
    world: tuple[WorldFault, ...] = ()
    area: TableArea | None = None  # where world faults set objects down

    @classmethod
    @config_loader
    def load(cls, name: str = "faults.yaml") -> FaultSettings:
        raw = load_yaml(name)
        where = str(name)
        checked_keys(raw, {"setup", "perception", "hang_after_s", "serve_again_s", "node", "world"},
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
            delay = _pair(require(entry, "delay_s", here), f"{here}.delay_s")
            first = _pair(entry.get("first_step", [0, 0]), f"{here}.first_step", int)
            nodes.append(NodeFault(str(node), during, delay, first))
        world, area = _world(raw.get("world"), where)
        try:
            return cls(
                setup=str(require(raw, "setup", where)),
                perception=str(require(raw, "perception", where)),
                hang_after_s=float(require(raw, "hang_after_s", where)),
                serve_again_s=float(require(raw, "serve_again_s", where)),
                nodes=tuple(nodes),
                world=world,
                area=area,
            )
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{where}: {exc}") from exc

    def fault(self, node: str) -> NodeFault:
        for fault in self.nodes:
            if fault.node == node:
                return fault
        raise ValueError(f"no fault for node {node!r} (have {[f.node for f in self.nodes]})")

    def world_fault(self, name: str) -> WorldFault:
        for fault in self.world:
            if fault.name == name:
                return fault
        raise ValueError(f"no world fault {name!r} (have {[f.name for f in self.world]})")


def _world(raw, where: str) -> tuple[tuple[WorldFault, ...], TableArea | None]:
    """The `world:` section: `area` and one entry per world fault (WORLD_FAULTS)."""
    if raw is None:
        return (), None
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: 'world' must map world faults (and 'area') to settings")
    checked_keys(raw, {"area", *WORLD_FAULTS}, f"{where}: world", "world fault settings")
    here = f"{where}: world.area"
    entry = checked_keys(require(raw, "area", f"{where}: world"), {"x", "y", "clearance_m"},
                         here, "the table area")  # fmt: skip
    x = _range(require(entry, "x", here), f"{here}.x")
    y = _range(require(entry, "y", here), f"{here}.y")
    clearance = float(require(entry, "clearance_m", here))
    if not clearance >= 0:
        raise ConfigError(f"{here}.clearance_m: must be >= 0, got {clearance}")
    faults = []
    for name, sizes in WORLD_FAULTS.items():
        if name not in raw:
            continue
        here = f"{where}: world.{name}"
        entry = checked_keys(raw[name], {"during", "delay_s", "first_step", *sizes}, here,
                             "a world fault")  # fmt: skip
        during = str(require(entry, "during", here))
        if during not in DURING + PRIMITIVES:
            raise ConfigError(
                f"{here}: during must be one of {DURING + PRIMITIVES}, got {during!r}"
            )
        given = {  # sizes >= 0; a turn either way
            k: (_range if k == "turn_deg" else _pair)(require(entry, k, here), f"{here}.{k}")
            for k in sizes
        }
        faults.append(
            WorldFault(
                name,
                during,
                _pair(require(entry, "delay_s", here), f"{here}.delay_s"),
                _pair(entry.get("first_step", [0, 0]), f"{here}.first_step", int),
                **given,
            )
        )
    return tuple(faults), TableArea(x, y, clearance)


def _range(value, where: str) -> tuple[float, float]:
    """[low, high] with low <= high, either sign."""
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(f"{where}: expected [low, high], got {value!r}")
    try:
        low, high = float(value[0]), float(value[1])
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from exc
    if not low <= high:
        raise ConfigError(f"{where}: expected low <= high, got {value!r}")
    return low, high


def _pair(value, where: str, kind=float) -> tuple:
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(f"{where}: expected [low, high], got {value!r}")
    low, high = kind(value[0]), kind(value[1])
    if not 0 <= low <= high:
        raise ConfigError(f"{where}: expected 0 <= low <= high, got {value!r}")
    return low, high


def step_kind(label: str) -> str:
    """A step label as execute_plan's feedback carries it (`pick(left,socket)`, `insert`)."""
    return "primitive" if step_action(label) in PRIMITIVES else "learned"


def step_action(label: str) -> str:
    return label.split("(", 1)[0]


def step_arguments(label: str) -> list[str]:
    """A step label's arm and object (`transfer(left,socket)` -> ['left', 'socket'])."""
    inner = label.partition("(")[2].rstrip(")")
    return [a for a in inner.split(",") if a]


@dataclass(frozen=True)
class Strike:
    """When a trial's fault strikes (see the module docstring)."""

    node: str
    during: str
    first_step: int
    delay_s: float
    # a world fault's sizes (0 for a node fault): how far, which way (rad), turned how far
    # (rad), lasting how long (s)
    offset_m: float = 0.0
    heading: float = 0.0
    turn: float = 0.0
    lasting_s: float = 0.0

    @classmethod
    def draw(cls, fault: NodeFault | WorldFault, seed: int) -> Strike:
        rng = np.random.default_rng([int(seed), zlib.crc32(fault.node.encode())])
        first = int(rng.integers(fault.first_step[0], fault.first_step[1] + 1))
        delay = float(rng.uniform(*fault.delay_s))
        if not isinstance(fault, WorldFault):
            return cls(fault.node, fault.during, first, delay)
        return cls(
            fault.name,
            fault.during,
            first,
            delay,
            offset_m=float(rng.uniform(*fault.offset_m)),
            heading=float(rng.uniform(-math.pi, math.pi)),
            turn=math.radians(float(rng.uniform(*fault.turn_deg))),
            lasting_s=float(rng.uniform(*fault.lasting_s)),
        )

    def due(self, index: int, label: str) -> bool:
        """Whether the step starting (its index in its plan, its label) is the one to strike in."""
        if index < self.first_step:
            return False
        if self.during in PRIMITIVES:
            return step_action(label) == self.during
        return self.during == "any" or step_kind(label) == self.during


@dataclass
class FaultTally:
    """One fault's counts over its trials (those in which it was injected); `node`: the node
    killed, or the world fault's name (`kind` world)."""

    node: str
    kind: str = "node"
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
            "node" if self.kind == "node" else "fault": self.node,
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
    """The JSON report: one entry per fault (node, or a world fault's name as `fault`; trials,
    succeeded, failed_cleanly, hung);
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
