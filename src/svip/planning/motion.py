"""Collision-free joint-space motions planned with OMPL (RRTConnect + path simplification),
checked by python-fcl against the arms, the table, the perceived objects and each other.

A measured start (or a demonstrated goal) may touch the padded shapes of perceived objects by a
few millimetres: with `endpoint_slack` the planner then moves from it to the nearest free
configuration within that joint distance (and from there plans as usual), instead of failing.

With `max_held_tilt` an object carried by the moving arm stays level: it tilts at most that far
from its attitude at the start (or as far as the goal tilts it, if more), so an upright pole is
carried upright instead of swung over on its side and dropped where it falls."""

from __future__ import annotations

import hashlib
import itertools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from svip.action_layout import ACTION_SIZE, ARM_JOINT_INDICES, ARM_JOINTS, ARMS
from svip.collision import CollisionWorld

ou.setLogLevel(ou.LogLevel.LOG_ERROR)

# OMPL draws every sampler's and simplifier's seed from one process-wide generator. It is
# seeded again before each motion, from the motion's own query (`_query_seed`), so that a motion
# is the same whatever was planned before it in the process; the lock keeps another thread's
# OMPL objects from taking seeds from it in between. Re-seeding logs an error ("changing seed
# now will not lead to deterministic sampling": true of samplers that exist already, and none
# of a motion's does), silenced for that call only.
_OMPL_LOCK = threading.Lock()

# A found path is simplified with fixed work (OMPL PathSimplifier, each step with its default
# attempts, the path's number of states): up to this many rounds of shortcuts, then of vertex
# reduction (each kind's rounds end once one changes nothing), then one collapse of close
# vertices. Never by time: a simplification cut short on a loaded machine drew fewer random
# numbers and left another path, and with once-per-process seeding every later sample differed.
SIMPLIFY_ROUNDS = 5


def _query_seed(seed: int, *parts: object) -> int:
    """A 31-bit seed (never 0, which OMPL refuses) from `seed` and the query's parts (arrays by
    their bytes), the same in every process (no Python hash)."""
    digest = hashlib.blake2b(digest_size=8)
    digest.update(str(int(seed)).encode())
    for part in parts:
        if isinstance(part, np.ndarray):
            digest.update(np.ascontiguousarray(part, dtype=np.float64).tobytes())
        else:
            digest.update(repr(part).encode())
    return int.from_bytes(digest.digest(), "little") % (2**31 - 1) + 1


def _seed_ompl(seed: int) -> None:
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed))
    finally:
        ou.setLogLevel(level)


LIMIT_SLACK = 0.01  # rad: a measured joint this far past its limit counts as on it
TILT_SLACK = 0.02  # rad: a held object's tilt at the goal, plus this, is allowed on the way

# the moving joints' indices in the 14-number configuration, for one arm or both
MOVING_JOINTS = {arm: list(range(ACTION_SIZE))[ARM_JOINTS[arm]] for arm in ARMS}
MOVING_JOINTS["both"] = [int(i) for i in ARM_JOINT_INDICES]


@dataclass(frozen=True)
class MotionResult:
    """A joint path (K, D) for the moving joints, or None with the reason it failed."""

    path: np.ndarray | None
    reason: str
    planning_time: float
    arm: str
    checks: int = 0  # configurations OMPL's search and simplification checked for collision

    @property
    def success(self) -> bool:
        return self.path is not None

    @property
    def timed_out(self) -> bool:
        """Failed for want of time or of work (no path found within the time limit or the
        budget of checks), not proven blocked."""
        return self.path is None and self.reason.startswith("no path within")

    @property
    def start_blocked(self) -> bool:
        """Failed because the start is in collision with no free configuration near it."""
        return self.path is None and self.reason == "start in collision"


class MotionPlanner:
    """Plans motions of one arm (6 joints) or both (12) with the other joints held fixed.

    `resolution` is OMPL's validity-checking resolution as a fraction of the space's extent.
    Every path it returns is free at configurations at most `check_step_rad` apart in any
    joint: the path is checked again after OMPL, whose checks at `resolution` are that far
    apart along the path's length but not in each joint (a simplified path clipped a 4 cm
    ball between two of them), and planned again when it fails. Checking finer costs every
    motion as much more: OMPL at 0.01 rad failed 1 s motions on two loaded cores.

    A motion's work is fixed by counts, never by the clock: the search ends at its first path
    or when `checks` configurations were checked, the simplification does a fixed number of
    steps, and OMPL is seeded for each motion from `seed` and the motion's query. The same
    query then gives the same path whatever the machine's load and whatever was planned
    before it; `time_limit` is only the safety net (a motion that runs out of it fails).
    """

    def __init__(
        self,
        world: CollisionWorld,
        resolution: float = 0.005,
        seed: int = 0,
        check_step_rad: float = 0.05,
    ) -> None:
        if not check_step_rad > 0:
            raise ValueError(f"check_step_rad must be > 0, got {check_step_rad}")
        self.world = world
        self.resolution = resolution
        self.check_step_rad = check_step_rad
        self.seed = int(seed)
        model, cfg = world.robot.model, world.robot.cfg
        self.bounds: dict[str, np.ndarray] = {}
        for arm in ARMS:
            ranges = [
                model.jnt_range[model.joint(cfg.joint_name(arm, j)).id] for j in cfg.arm_joints
            ]
            self.bounds[arm] = np.array(ranges, dtype=np.float64)
        self.bounds["both"] = np.vstack([self.bounds["left"], self.bounds["right"]])

    def _check(self, arm: str, q: np.ndarray) -> None:
        if arm not in MOVING_JOINTS:
            raise ValueError(f"arm must be one of {sorted(MOVING_JOINTS)}, got {arm!r}")
        q = np.asarray(q)
        if q.shape != (ACTION_SIZE,) or not np.all(np.isfinite(q)):
            raise ValueError(
                f"configuration must be {ACTION_SIZE} finite numbers, got shape {q.shape}"
            )

    def within_bounds(self, arm: str, joints: np.ndarray) -> bool:
        b = self.bounds[arm]
        return bool(np.all(joints >= b[:, 0] - 1e-9) and np.all(joints <= b[:, 1] + 1e-9))

    def plan(
        self,
        arm: str,
        start: np.ndarray,
        goal: np.ndarray,
        ignore: tuple[str, ...] = (),
        time_limit: float = 1.0,
        endpoint_slack: float = 0.0,
        max_held_tilt: float | None = None,
        held_contact_goal: bool = False,
        checks: int | None = None,
    ) -> MotionResult:
        """Plan `arm`'s joints from start to goal (both 14-number configurations; the joints
        that do not move are taken from start).

        With endpoint_slack > 0 (rad), a start or goal in collision is joined by a straight
        segment to the nearest free configuration at most that far in every joint (a short
        retreat out of a touching contact), and the path is planned between the free ones; an
        goal where the two arms (or what they hold) touch each other is never excused, but with
        held_contact_goal one where only what an arm holds touches the other arm is (a learned
        skill's demonstrated start: the handoff's taker's open fingers around the held cube),
        joined by such a segment too; the arms' own links touching never are.
        With max_held_tilt (rad), what the moving arm holds is kept within that tilt.
        `checks`: the search's budget, configurations checked for collision in all its
        attempts together; None for no budget but `time_limit` (which bounds every motion)."""
        t0 = time.perf_counter()
        self._check(arm, start)
        self._check(arm, goal)
        index = MOVING_JOINTS[arm]
        base = np.asarray(start, dtype=np.float64).copy()
        # a measured start a hair past a limit (a joint held at it) starts on the limit
        b = self.bounds[arm]
        near = np.all(base[index] >= b[:, 0] - LIMIT_SLACK) and np.all(
            base[index] <= b[:, 1] + LIMIT_SLACK
        )
        if near:
            base[index] = np.clip(base[index], b[:, 0], b[:, 1])
        q_start, q_goal = base[index], np.asarray(goal, dtype=np.float64)[index]
        # every random number of this motion comes from its query (and the planner's seed)
        seed = _query_seed(
            self.seed, arm, base, q_goal, ignore, endpoint_slack, max_held_tilt, held_contact_goal
        )
        rng = np.random.default_rng(seed)

        def elapsed() -> float:
            return time.perf_counter() - t0

        goal_q = base.copy()
        goal_q[index] = q_goal
        level = self._level(arm, goal_q, max_held_tilt)

        def configuration(joints: np.ndarray) -> np.ndarray:
            q = base.copy()
            q[index] = joints
            return q

        def free(joints: np.ndarray) -> bool:
            q = configuration(joints)
            return level(q) and not self.world.in_collision(q, ignore)

        ends = {}
        for name, joints in (("start", q_start), ("goal", q_goal)):
            if not self.within_bounds(arm, joints):
                return MotionResult(None, f"{name} outside joint limits", elapsed(), arm)
            if free(joints):
                ends[name] = joints
            elif (
                name == "goal"
                and self.world.arms_touch(configuration(joints))
                and (not held_contact_goal or self.world.links_touch(configuration(joints)))
            ):
                return MotionResult(None, "goal touches the other arm", elapsed(), arm)
            else:
                ends[name] = self.free_nearby(arm, free, joints, endpoint_slack, rng)
            if ends[name] is None:
                return MotionResult(None, f"{name} in collision", elapsed(), arm)
        a, b = ends["start"], ends["goal"]
        spent = 0
        if self._segment_free(arm, free, a, b) and self.path_free(free, np.stack([a, b])):
            path, how = np.stack([a, b]), "direct"
        else:
            path, how = None, "planned"
            end = t0 + time_limit
            attempt = 0
            while path is None and time.perf_counter() < end:
                if checks is not None and spent >= checks:
                    return MotionResult(
                        None, f"no path within {checks} checks", elapsed(), arm, spent
                    )
                left = None if checks is None else checks - spent
                path, used = self._rrt_connect(arm, free, a, b, end, left, seed + attempt)
                spent, attempt = spent + used, attempt + 1
                if path is not None and not self.path_free(free, path):
                    path = None  # clipped between OMPL's checks: plan again
        if path is None:
            return MotionResult(None, f"no path within {time_limit:.1f} s", elapsed(), arm, spent)
        if a is not q_start:
            path, how = np.vstack([q_start, path]), f"{how}, from a start in contact"
        if b is not q_goal:
            path, how = np.vstack([path, q_goal]), f"{how}, to a goal in contact"
        return MotionResult(path, how, elapsed(), arm, spent)

    def _level(
        self, arm: str, goal: np.ndarray, max_tilt: float | None
    ) -> Callable[[np.ndarray], bool]:
        """Whether the objects the moving arm(s) hold stay within max_tilt (or the goal's tilt,
        when the goal itself tilts them more) of their attitude when attached."""
        arms = ("left", "right") if arm == "both" else (arm,)
        held = [a for a in arms if a in self.world.attachments]
        if max_tilt is None or not held:
            return lambda _q: True
        bounds = {a: max(max_tilt, self.world.held_tilt(a, goal) + TILT_SLACK) for a in held}
        return lambda q: all(self.world.held_tilt(a, q) <= b for a, b in bounds.items())

    def free_nearby(
        self,
        arm: str,
        free,
        joints: np.ndarray,
        slack: float,
        rng: np.random.Generator,
        tries: int = 96,
    ) -> np.ndarray | None:
        """The first free configuration found among `tries` random ones at each of growing
        joint distances (up to `slack` in the largest joint) from `joints`, within the joint
        limits; None if there is none. 24 a distance missed the handoff's demonstrated start
        (test_motion) for 3 of 20 seeds of the draw, 96 for none (at most 480 checks)."""
        if slack <= 0:
            return None
        for radius in slack * np.array([0.125, 0.25, 0.5, 0.75, 1.0]):
            steps = rng.uniform(-1.0, 1.0, (tries, len(joints)))
            steps *= radius / np.max(np.abs(steps), axis=1, keepdims=True)
            for candidate in joints + steps:
                if self.within_bounds(arm, candidate) and free(candidate):
                    return candidate
        return None

    def _segment_free(self, arm: str, free, a: np.ndarray, b: np.ndarray) -> bool:
        """The straight segment a-b checked at OMPL's resolution (fraction of the extent)."""
        extent = np.linalg.norm(self.bounds[arm][:, 1] - self.bounds[arm][:, 0])
        steps = max(2, int(np.ceil(np.linalg.norm(b - a) / (self.resolution * extent))) + 1)
        return all(free(a + (b - a) * s) for s in np.linspace(0.0, 1.0, steps))

    def path_free(self, free, path: np.ndarray) -> bool:
        """Every configuration of the path, check_step_rad apart in the joint that moves most
        along each segment (its corners included), is free."""
        for a, b in itertools.pairwise(path):
            steps = max(1, int(np.ceil(np.max(np.abs(b - a)) / self.check_step_rad)))
            if not all(free(a + (b - a) * s) for s in np.linspace(0.0, 1.0, steps + 1)[1:]):
                return False
        return bool(free(path[0]))

    def _rrt_connect(
        self, arm, free, q_start, q_goal, end: float, checks: int | None, seed: int
    ) -> tuple[np.ndarray | None, int]:
        """RRTConnect from q_start to q_goal, simplified, with OMPL seeded by `seed`: the path
        (or None) and the configurations checked. The search stops at its first path, after
        `checks` configurations (None: no such budget) or at `end` (perf_counter). With a
        budget (a planning call's motion) a path whose search or simplification `end` cut is no
        path: it would differ from the uncut one, and the call's deadline has passed anyway.
        Without one (the executive's motions, bounded by seconds alone) a simplification cut
        keeps the path as far as it got: every step of it keeps the path valid, and a loaded
        machine then moves along a longer path rather than failing the step."""
        dof = len(q_start)
        checked = [0]

        def valid(s) -> bool:
            checked[0] += 1
            return bool(free(np.fromiter((s[i] for i in range(dof)), float, dof)))

        def out_of_time() -> bool:
            return time.perf_counter() >= end

        with _OMPL_LOCK:
            _seed_ompl(seed)
            space = ob.RealVectorStateSpace(dof)
            bounds = ob.RealVectorBounds(dof)
            for i, (lo, hi) in enumerate(self.bounds[arm]):
                bounds.setLow(i, float(lo))
                bounds.setHigh(i, float(hi))
            space.setBounds(bounds)
            setup = og.SimpleSetup(space)
            setup.setStateValidityChecker(valid)
            info = setup.getSpaceInformation()
            info.setStateValidityCheckingResolution(self.resolution)
            start, goal = space.allocState(), space.allocState()
            for i in range(dof):
                start[i], goal[i] = float(q_start[i]), float(q_goal[i])
            setup.setStartAndGoalStates(start, goal)
            setup.setPlanner(og.RRTConnect(info))
            # RRTConnect ends at its first exact path; the condition is asked once an iteration
            if checks is None:
                stop = ob.PlannerTerminationCondition(out_of_time)
            else:
                stop = ob.PlannerTerminationCondition(lambda: checked[0] >= checks or out_of_time())
            setup.solve(stop)
            if not setup.haveExactSolutionPath() or out_of_time():
                return None, checked[0]
            path = setup.getSolutionPath()
            simplifier = setup.getPathSimplifier()
            cut = False
            for step in (simplifier.partialShortcutPath, simplifier.reduceVertices):
                for _ in range(SIMPLIFY_ROUNDS):
                    if cut or (cut := out_of_time()):
                        break
                    if not step(path):
                        break
            if not cut:
                simplifier.collapseCloseVertices(path)
            if (cut or out_of_time()) and checks is not None:
                return None, checked[0]
            joints = np.array(
                [[path.getState(k)[i] for i in range(dof)] for k in range(path.getStateCount())]
            )
        return joints, checked[0]
