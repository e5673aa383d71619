"""World faults the simulated cell injects (the referee's side of the cell, as the simulator
is): at a simulated time it is told, it sets an object down elsewhere on the table (knocked
out of a gripper, or moved under a plan), delivers no camera frames for a while, or holds the
action stream still (a learned policy that stalls).

Nothing that acts is told: the executive sees a knocked object only as a gripper that closed
on nothing and an object seen elsewhere, lost frames as frames that do not come, a stall as
arms that stand still. Each fault is scheduled by whoever runs the trial (the fault benchmark,
svip.benchmarks.world_faults) and applied by the cell's own control step (CellBridge.step),
its camera (CellBridge.frames_lost) and its action input (CellBridge.submit_action).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from svip.cell.env import InsertionCell
from svip.cell.setups import ObjectPose


@dataclass(frozen=True)
class TableArea:
    """Where on the table an object may be set down (world x, y ranges, metres) and how far
    its footprint keeps from the other objects' (xy, metres)."""

    x: tuple[float, float]
    y: tuple[float, float]
    clearance_m: float

    def contains(self, xy) -> bool:
        return self.x[0] <= xy[0] <= self.x[1] and self.y[0] <= xy[1] <= self.y[1]


@dataclass
class Relocation:
    """Set `obj` down at `at_s` (simulated): `offset_m` from where it is now (`from_gripper`:
    from below the gripper holding it) in the direction `heading` (rad, world), its yaw turned
    by `turn` (rad). The direction is turned in steps of 45 deg until the spot is in `area`."""

    obj: str
    at_s: float
    offset_m: float
    heading: float
    turn: float
    area: TableArea
    from_gripper: str | None = None  # the arm whose gripper the object is knocked out of


@dataclass
class Window:
    """A simulated time window [start_s, start_s + duration_s)."""

    start_s: float
    duration_s: float
    noted: bool = False  # its start was logged

    def covers(self, t: float) -> bool:
        return self.start_s <= t < self.start_s + self.duration_s


@dataclass
class WorldFaults:
    """The faults scheduled for one trial's cell, and what the cell did (`log`, one line per
    fault applied, for the benchmark's record; never shown to what acts)."""

    relocations: list[Relocation] = field(default_factory=list)
    blackouts: list[Window] = field(default_factory=list)
    stalls: list[Window] = field(default_factory=list)
    log: list[str] = field(default_factory=list)
    on_applied: Callable[[str], None] | None = None
    _held_action: np.ndarray | None = None

    # -- scheduling (the benchmark) ---------------------------------------------------------
    def relocate(self, relocation: Relocation) -> None:
        self.relocations.append(relocation)

    def lose_frames(self, start_s: float, duration_s: float) -> None:
        self.blackouts.append(Window(start_s, duration_s))

    def stall(self, start_s: float, duration_s: float) -> None:
        self.stalls.append(Window(start_s, duration_s))

    # -- the cell's side --------------------------------------------------------------------
    def after_step(self, cell: InsertionCell) -> None:
        """Apply the relocations that are due, note blackouts that began (called after each
        control step)."""
        due = [r for r in self.relocations if cell.time >= r.at_s]
        for relocation in due:
            self.relocations.remove(relocation)
            self._note(f"t={cell.time:.2f} s: {self._relocate(cell, relocation)}")
        self.frames_lost(cell.time)

    def frames_lost(self, t: float) -> bool:
        """Whether the camera delivers no frame at simulated time t."""
        lost = [w for w in self.blackouts if w.covers(t)]
        for window in lost:
            if not window.noted:
                window.noted = True
                self._note(f"t={t:.2f} s: camera frames lost for {window.duration_s:.1f} s")
        return bool(lost)

    def action(self, t: float, action: np.ndarray, command: np.ndarray) -> np.ndarray:
        """The action the cell takes in: during a stall the command as it stood when the
        stall began (the arms hold still), else `action` itself."""
        if not any(w.covers(t) for w in self.stalls):
            self._held_action = None
            return action
        if self._held_action is None:
            self._held_action = np.array(command, dtype=np.float64)
            window = next(w for w in self.stalls if w.covers(t))
            self._note(f"t={t:.2f} s: the action stream held still for {window.duration_s:.1f} s")
        return self._held_action.copy()

    def _note(self, text: str) -> None:
        self.log.append(text)
        if self.on_applied is not None:
            self.on_applied(text)

    def _relocate(self, cell: InsertionCell, r: Relocation) -> str:
        state = cell.object_state(r.obj)
        origin = state.position[:2]
        if r.from_gripper is not None:
            origin = cell.gripper_centre(r.from_gripper)[:2]
            lifted = state.position[2] - cell.rest_z(r.obj)
            if lifted < 0.02:  # not carried (dropped already, or never picked): nothing to knock
                return f"{r.obj} not carried ({lifted * 100:.1f} cm up): not knocked"
        spot = self._free_spot(cell, r, origin)
        if spot is None:
            return f"{r.obj}: no free spot {r.offset_m * 100:.0f} cm away: not moved"
        yaw = _yaw(state.quaternion) + r.turn
        cell.set_down(r.obj, ObjectPose(float(spot[0]), float(spot[1]), yaw))
        moved = float(np.linalg.norm(spot - state.position[:2]))
        how = f"knocked out of the {r.from_gripper} gripper" if r.from_gripper else "moved"
        return (
            f"{r.obj} {how}: set down at ({spot[0]:.3f}, {spot[1]:.3f}), {moved * 100:.1f} cm "
            f"from where it was, turned {math.degrees(r.turn):.0f} deg"
        )

    def _free_spot(self, cell: InsertionCell, r: Relocation, origin) -> np.ndarray | None:
        """The first of 8 headings (r.heading, then 45 deg on each time) whose spot lies in the
        area and keeps the clearance from the other free objects."""
        objects = cell.cfg.objects
        mine = max(objects[r.obj].shape.footprint_half)
        others = [
            (cell.object_state(n).position[:2], max(objects[n].shape.footprint_half))
            for n in cell.setup.objects  # the placed ones
            if n != r.obj and objects[n].free
        ]
        for k in range(8):
            heading = r.heading + k * math.pi / 4
            step = np.array([math.cos(heading), math.sin(heading)])
            spot = np.asarray(origin) + r.offset_m * step
            if not r.area.contains(spot):
                continue
            if all(np.linalg.norm(spot - p) >= mine + h + r.area.clearance_m for p, h in others):
                return spot
        return None


def _yaw(quaternion: np.ndarray) -> float:
    w, x, y, z = quaternion
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
