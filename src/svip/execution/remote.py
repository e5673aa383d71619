"""What an executive needs from a cell that runs in other processes (the ROS node graph), kept
free of ROS so that it can be tested alone:

- `RemoteSkill`: a learned skill whose policy runs elsewhere (the policy runner node); it
  stands in the executive's policy table and names the skill and its objects;
- `StepSummary`: a plan step as a message carries it (kind, action, arguments, the sub-goal
  literals a scene graph monitor can check, the planned joint paths per arm);
- `TrajectoryWatch`: when a trajectory sent to a bridge has run (from the bridge's step
  counter and its busy arms);
- `perception_from_parts`: a `Perception` from a labelled scene cloud and detected objects, as
  the perception node publishes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from svip.cell.objects import ObjectRegistry, object_registry
from svip.perception.clouds import Perception
from svip.planning.tamp import PlanStep
from svip.skills.operators import DomainModel

# Predicates of Pr(G) a scene graph monitor can observe; continuous arguments are left out.
OBSERVABLE = ("AtConf", "AtGrasp", "AtPose", "On", "In", "Contact", "HandEmpty")
CONTINUOUS_TYPES = ("conf", "pose", "grasp", "traj")


@dataclass(frozen=True)
class RemoteSkill:
    """A learned skill run by another process; `reset`/`step` are not available here."""

    name: str
    objects: tuple[str, ...] = ("peg", "socket")

    def reset(self, seed: int | None = None) -> None:
        raise RuntimeError(f"skill '{self.name}' runs in the policy runner, not in this process")

    def step(self, proprio: np.ndarray, clouds: list[np.ndarray]) -> np.ndarray:
        raise RuntimeError(f"skill '{self.name}' runs in the policy runner, not in this process")


@dataclass(frozen=True)
class StepSummary:
    kind: str
    action: str
    arguments: list[str]  # "?param=value" in the schema's order
    subgoal: list[str]  # observable positive effects, e.g. "(AtGrasp left peg)"
    paths: dict[str, np.ndarray] = field(default_factory=dict)  # arm -> planned joint path


def summarize(step: PlanStep, domain: DomainModel) -> StepSummary:
    schema = domain.action(step.action)
    types = dict(schema.parameters)
    arguments = [f"{p}={step.arguments[p]}" for p, _ in schema.parameters if p in step.arguments]
    subgoal = []
    for atom in schema.add:
        if atom[0] not in OBSERVABLE:
            continue
        terms = [
            step.arguments.get(t, t)
            for t in atom[1:]
            if not (t.startswith("?") and types.get(t) in CONTINUOUS_TYPES)
        ]
        subgoal.append(f"({' '.join([atom[0], *terms])})")
    return StepSummary(step.kind, step.action, arguments, subgoal, _paths(step))


def _paths(step: PlanStep) -> dict[str, np.ndarray]:
    """The joint path the planner bound for a primitive (re-planned when the step runs)."""
    if step.arm is None:
        return {}
    value = step.values.get("?t")
    if isinstance(value, dict) and "paths" in value:  # place-joined: both arms' carry
        return {arm: np.asarray(p, dtype=np.float64) for arm, p in value["paths"].items()}
    if isinstance(value, dict):
        value = value.get("path")
    if value is None:
        return {}
    path = np.asarray(value, dtype=np.float64)
    return {step.arm: path} if path.ndim == 2 and path.shape[1] == 6 and len(path) else {}


@dataclass
class TrajectoryWatch:
    """A trajectory of `steps` control steps, ending at `final` (the arm's 6 joints, or 6 joints
    and gripper), sent to a bridge whose step counter read `start_steps` just before. It has
    run when the bridge has received it (the arm was seen busy, or the bridge's command for
    the arm is the trajectory's end), the arm is no longer busy, and the counter has passed
    the trajectory's end. A bridge stepping on the wall clock (its counter running on) that
    was never seen busy nor commanding the end: `margin_steps` past the end."""

    arm: str
    start_steps: int
    steps: int
    final: np.ndarray | None = None
    margin_steps: int = 50
    tolerance: float = 1e-3
    seen_busy: bool = False

    def update(
        self, control_steps: int, busy_arms: list[str], command: np.ndarray | None = None
    ) -> bool:
        """True when the trajectory has run, given the bridge's status and its last applied
        command for this arm (as many numbers as `final`, or None when not known)."""
        if self.arm in busy_arms:
            self.seen_busy = True
            return False
        end = self.start_steps + self.steps
        received = self.seen_busy or control_steps >= end + self.margin_steps
        if not received and command is not None and self.final is not None:
            gap = np.abs(np.asarray(command, dtype=np.float64) - self.final)
            received = control_steps > self.start_steps and float(gap.max()) < self.tolerance
        return received and control_steps >= end


def trajectory_steps(duration_s: float, dt: float) -> int:
    return math.ceil(duration_s / dt - 1e-9)


def perception_from_parts(
    points: np.ndarray,
    labels: np.ndarray,
    objects: dict,
    stamp: float,
    min_points: int = 8,
    registry: ObjectRegistry | None = None,
) -> Perception:
    """A Perception from the perception node's outputs: the labelled scene cloud and the
    detected objects (name -> svip.bags.episode.ObjectSample). Each object's cloud is the
    scene cloud's points with its label (the node publishes the filtered object clouds in
    the scene cloud). The labels are the declared objects' (default: config/objects.yaml)."""
    registry = registry if registry is not None else object_registry()
    labels = np.asarray(labels)
    seen = Perception(scene_cloud=np.asarray(points, dtype=np.float64), labels=labels, stamp=stamp)
    for name, sample in objects.items():
        cloud = seen.scene_cloud[labels == registry.label_of(name)]
        if len(cloud) < min_points or sample.half_extents is None:
            continue
        seen.object_clouds[name] = cloud
        seen.object_centres[name] = np.asarray(sample.position, dtype=np.float64)
        seen.object_yaw[name] = sample.yaw
        seen.object_half_extents[name] = np.asarray(sample.half_extents, dtype=np.float64)
    return seen
