"""The referee: the simulator's judgement of a trial, for the evaluation harness only.

The referee is the one reader of the simulator's truth (contacts, true poses, the insertion's
reward) besides tests and the scripted demonstrator. Nothing that acts (executive, policies,
planner, perception, monitor, nodes) may read it: on the real cell it does not exist. It offers

- `goal_holds(goal)`: a goal formula judged on true poses and contacts: `(DoneBiOp s)` for a
  BiOperation s the cell's task judges (config/tasks.yaml) when its success rule has held
  since the reset (`insert`: the peg has touched the pin, reward 4, ACT's
  success rule; `handoff`: reward 4 with the right gripper let go), `(On o r)` when o
  rests inside region r's footprint (or on the table, `r` = table), `(In bin o)` when o lies in
  the bin, `(Contact a b)` when a geom of a touches one of b now (the peg still in the socket
  once the joined pair is put down), conjunctions and negations of these;
- obstacle contacts: each control step (the cell's step hook), every contact of an obstacle of
  the setup (the pole of `unsafe`) with anything but a gripper finger (which may pick or place
  it) or the surface it stands on is recorded; a trial with one fails, as does one that leaves
  an obstacle not upright;
- the episode limit: past `episode_limit_s` of simulated time, counted over every control step
  of the trial (replans included), the trial has failed; in process the next step raises
  EpisodeLimitReached, which ends it (`stop_at_limit`); the bridge node's referee only judges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from svip.cell.env import Cell
from svip.config import ConfigError, load_yaml
from svip.scene_graph.settings import Region
from svip.skills.pddl import conjunction, parse_sexpr

TABLE = "table"


class EpisodeLimitReached(RuntimeError):
    """The trial's simulated time passed the episode limit: it is over, and failed."""


@dataclass(frozen=True)
class RefereeSettings:
    """The referee's rules (config/evaluation.yaml `referee:`)."""

    episode_limit_s: float
    planning_limit_s: float
    upright_max_tilt_deg: float
    rest_height_tolerance_m: float
    allowed_obstacle_contacts: tuple[str, ...]  # geom-name substrings an obstacle may touch
    obstacles: tuple[str, ...]  # objects that are obstacles wherever a setup places them

    @classmethod
    def load(cls, name: str = "evaluation.yaml") -> RefereeSettings:
        raw = load_yaml(name)
        try:
            ref = raw["referee"]
            settings = cls(
                episode_limit_s=float(ref["episode_limit_s"]),
                planning_limit_s=float(ref["planning_limit_s"]),
                upright_max_tilt_deg=float(ref["upright_max_tilt_deg"]),
                rest_height_tolerance_m=float(ref["rest_height_tolerance_m"]),
                allowed_obstacle_contacts=tuple(str(v) for v in ref["allowed_obstacle_contacts"]),
                obstacles=tuple(str(v) for v in ref["obstacles"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{name}: referee: missing or bad key ({exc})") from exc
        if not settings.episode_limit_s > 0 or not settings.planning_limit_s > 0:
            raise ConfigError(f"{name}: referee: the episode and planning limits must be > 0")
        return settings


@dataclass
class Verdict:
    """What the referee says of a trial."""

    success: bool
    reason: str
    goal_holds: bool
    max_reward: int
    obstacle_contacts: list[str] = field(default_factory=list)
    obstacles_upright: bool = True
    control_steps: int = 0
    sim_time_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {
            "success": self.success,
            "reason": self.reason,
            "goal_holds": self.goal_holds,
            "max_reward": self.max_reward,
            "obstacle_contacts": list(self.obstacle_contacts),
            "obstacles_upright": self.obstacles_upright,
            "control_steps": self.control_steps,
            "sim_time_s": round(self.sim_time_s, 3),
        }


def verdict_line(verdict: Any, wall_s: float) -> str:
    """One report line of a judged trial: `verdict` is a JudgeTrial reply (or anything with its
    fields). For reports of evaluation runs only; nothing that acts reads the referee."""
    outcome = "SUCCESS" if verdict.trial_success else "FAILURE"
    return (
        f"referee (simulator truth, evaluation only): {outcome}: {verdict.reason}; reward "
        f"{verdict.reward} (max {verdict.max_reward}), {verdict.control_steps} control steps "
        f"({verdict.time:.1f} s simulated, {wall_s:.1f} s wall)"
    )


class Referee:
    """Judges one trial of `cell` (reset already) against a goal; see the module docstring.
    `regions` are the named regions a goal may use (the scene graph's and `--region`'s)."""

    def __init__(
        self,
        cell: Cell,
        settings: RefereeSettings | None = None,
        regions: tuple[Region, ...] = (),
        obstacles: tuple[str, ...] | None = None,
        stop_at_limit: bool = True,
    ) -> None:
        self.cell = cell
        self.stop_at_limit = stop_at_limit
        self.settings = settings or RefereeSettings.load()
        self.regions = {r.name: r for r in regions}
        if obstacles is None:  # the configured obstacles this setup places
            obstacles = tuple(n for n in cell.object_names if n in self.settings.obstacles)
        self.obstacles = obstacles
        model = cell.model
        self._obstacle_geoms = {g: name for name in obstacles for g in cell.object_geom_ids(name)}
        allowed = self.settings.allowed_obstacle_contacts
        self._allowed = {
            g for g in range(model.ngeom) if any(a in (model.geom(g).name or "") for a in allowed)
        }
        self.contacts: dict[str, float] = {}  # "pole-<geom>" -> first simulated time
        self.limit_steps = math.floor(self.settings.episode_limit_s / cell.cfg.control_dt + 1e-9)
        cell.step_hooks.append(self._after_step)

    def close(self) -> None:
        if self._after_step in self.cell.step_hooks:
            self.cell.step_hooks.remove(self._after_step)

    # -- per step ---------------------------------------------------------------------------
    def _after_step(self) -> None:
        if self._obstacle_geoms:
            self._record_obstacle_contacts()
        if self.stop_at_limit and self.over_limit():
            raise EpisodeLimitReached(self.limit_message())

    def over_limit(self) -> bool:
        return self.cell.step_count > self.limit_steps

    def limit_message(self) -> str:
        return f"episode limit of {self.settings.episode_limit_s:g} s simulated time reached"

    def _record_obstacle_contacts(self) -> None:
        data, model = self.cell.data, self.cell.model
        for k in range(data.ncon):
            g1, g2 = int(data.contact.geom1[k]), int(data.contact.geom2[k])
            for mine, other in ((g1, g2), (g2, g1)):
                name = self._obstacle_geoms.get(mine)
                if name is None or other in self._allowed or other in self._obstacle_geoms:
                    continue
                key = f"{name}-{model.geom(other).name or f'geom {other}'}"
                self.contacts.setdefault(key, round(self.cell.time, 3))

    # -- goals ------------------------------------------------------------------------------
    def done(self, skill: str) -> bool:
        """DoneBiOp(skill) by the simulator, for a skill the cell's task judges (tasks.yaml):
        its success rule held since the reset (svip.cell.reward)."""
        if skill not in self.cell.task.skills:
            judged = ", ".join(self.cell.task.skills)
            raise ValueError(f"the referee cannot judge DoneBiOp {skill!r} (it judges: {judged})")
        return self.cell.skill_done(skill)

    def upright(self, name: str) -> bool:
        _, x, y, _ = self.cell.object_state(name).quaternion
        up_z = 1.0 - 2.0 * (x * x + y * y)  # the body's z axis, world z component
        return up_z >= math.cos(math.radians(self.settings.upright_max_tilt_deg))

    def _touched_by_finger(self, name: str) -> bool:
        data, mine = self.cell.data, set(self.cell.object_geom_ids(name))
        fingers = {g for g in self._allowed if "finger" in (self.cell.model.geom(g).name or "")}
        for k in range(data.ncon):
            pair = {int(data.contact.geom1[k]), int(data.contact.geom2[k])}
            if pair & mine and pair & fingers:
                return True
        return False

    def _touching(self, first: str, second: str) -> bool:
        """A geom of one object touches a geom of the other in the simulator now (a peg left in
        its socket touches the socket's walls; one fallen out of it, nothing of it)."""
        data = self.cell.data
        mine, theirs = set(self.cell.object_geom_ids(first)), set(self.cell.object_geom_ids(second))
        for k in range(data.ncon):
            a, b = int(data.contact.geom1[k]), int(data.contact.geom2[k])
            if (a in mine and b in theirs) or (a in theirs and b in mine):
                return True
        return False

    def _rests_on(self, name: str, region: Region | None) -> bool:
        position = self.cell.object_state(name).position
        rest_z = self.cell.rest_z(name)  # its centre's height resting on the table
        surface = 0.0 if region is None else region.z
        if abs(position[2] - (surface + rest_z)) > self.settings.rest_height_tolerance_m:
            return False
        if region is not None and not region.contains_xy(position):
            return False
        return not self._touched_by_finger(name)

    def _atom(self, atom: tuple[str, ...]) -> bool:
        head, args = atom[0], atom[1:]
        if head == "DoneBiOp" and len(args) == 1:
            return self.done(args[0])
        if head == "On" and len(args) == 2:
            obj, region = args
            self._check_object(obj)
            if region == TABLE:
                return self._rests_on(obj, None)
            if region not in self.regions:
                raise ValueError(f"the referee knows no region {region!r}")
            return self._rests_on(obj, self.regions[region])
        if head == "Contact" and len(args) == 2:
            for name in args:
                self._check_object(name)
            return self._touching(*args)
        if head == "In" and len(args) == 2:
            container, obj = args
            self._check_object(obj)
            box = self.regions.get(container)
            if box is None or not box.container:
                raise ValueError(f"the referee knows no container {container!r}")
            position = self.cell.object_state(obj).position
            return box.contains_xy(position) and position[2] < box.z + 0.1
        raise ValueError(f"the referee cannot judge ({' '.join(atom)})")

    def _check_object(self, name: str) -> None:
        if name not in self.cell.object_names:
            raise ValueError(f"the referee knows no object {name!r}")

    def goal_holds(self, goal: str) -> bool:
        """Every literal of `goal` (PDDL) in the simulated state; ValueError for what the
        referee cannot judge."""
        literals = conjunction(parse_sexpr(goal), "goal")
        if not literals:  # as the planner: "(and)" asks for nothing, and judges nothing
            raise ValueError("goal: empty conjunction")
        return all(self._atom(tuple(lit.atom)) == lit.positive for lit in literals)

    # -- the verdict ------------------------------------------------------------------------
    def _watch_success_hold(self) -> None:
        """A task success rule that holds now but not yet for the task's success_hold_s is
        watched to its end, the arms holding their last commands: the robot stops when it sees
        the effect (the handoff: the left holds the cube, the right has opened), and whether
        that state lasts is for the referee to see, not a race against the robot's camera. At
        most success_hold_s more; the steps count in the trial's control steps and time."""
        for _ in range(self.cell.success_steps_pending()):
            self.cell.step(self.cell.command)
            if not self.cell.success_steps_pending():  # it counts now, or it broke
                break

    def verdict(self, goal: str, over: str = "") -> Verdict:
        """The trial's outcome: its goal holds, no obstacle was touched but by a finger, every
        obstacle stands upright, and it ended within the episode limit (`over`: why it did
        not end by itself, e.g. the limit's message)."""
        holds = self.goal_holds(goal)  # a goal the referee cannot judge fails here, untouched
        if not over and self.over_limit():
            over = self.limit_message()
        if not over and self.cell.success_steps_pending():
            self._watch_success_hold()
            holds = self.goal_holds(goal)
        upright = all(self.upright(name) for name in self.obstacles)
        reasons = []
        if over:
            reasons.append(over)
        if not holds:
            reasons.append(f"goal {goal} does not hold")
        if self.contacts:
            reasons.append(f"obstacle touched: {', '.join(sorted(self.contacts))}")
        if not upright:
            reasons.append("an obstacle does not stand upright")
        success = not reasons
        return Verdict(
            success=success,
            reason="; ".join(reasons) if reasons else "goal holds",
            goal_holds=holds,
            max_reward=int(self.cell.max_reward),
            obstacle_contacts=sorted(self.contacts),
            obstacles_upright=upright,
            control_steps=int(self.cell.step_count),
            sim_time_s=float(self.cell.time),
        )
