"""Switching conditions drawn from the demonstrations themselves: the nonparametric baseline of
the learned generators (and an FCL stand-in for the learned validator), behind the same
`SkillModels` interface the planner's streams use.

- tau_o: a recorded pick's approach in the object's frame, placed on the object's frame as
  perceived now (centre and principal-axis yaw of its cloud);
- q = <q_pre, q_eff>: a recorded bimanual start/end pair;
- SafeBiOp distance: FCL distance between the arms and the obstacle at q_pre, q_eff and
  between them (the labels the learned validator is trained on, computed on the spot).
It is used to compare against the DDPM generators and to test the planner without training.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from svip.action_layout import with_grippers
from svip.cell.scene import build_model
from svip.collision import CollisionWorld, Shape, fit_box
from svip.scene_graph.dataset import SkillDataset
from svip.scene_graph.poses import make_pose


def pose7_to_matrix(pose: np.ndarray) -> np.ndarray:
    from svip.cell.kinematics import Pose

    return Pose.from_quaternion(pose[:3], pose[3:7]).matrix


def cloud_frame(cloud: np.ndarray, height: float | None = None) -> np.ndarray:
    """The object's frame from its cloud: box centre and principal-axis yaw in (-pi/2, pi/2].
    A top camera sees an object's upper faces only and its box is stood on the table; given
    the object's full `height`, the centre is that far below its top over two (an object
    lifted in a gripper: otherwise its frame, and a recorded approach put on it, would be
    half its lift below it)."""
    box = fit_box(cloud)
    yaw = float(np.arctan2(box.rotation[1, 0], box.rotation[0, 0]))
    yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2
    T = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = box.position
    if height is not None:
        T[2, 3] = float(np.max(cloud[:, 2])) - 0.5 * height
    return T


class DemonstrationModels:
    def __init__(self, dataset: SkillDataset, sweep_steps: int = 5) -> None:
        self.dataset = dataset
        self.taus: dict[str, list[np.ndarray]] = {}
        tops: dict[str, list[float]] = {}
        for pick in dataset.picks:
            tau = np.array([pose7_to_matrix(p) for p in pick.tau_object])
            self.taus.setdefault(pick.obj, []).append(tau)
            if len(pick.cloud):  # recorded resting on the table (z = 0): its top is its height
                tops.setdefault(pick.obj, []).append(float(np.max(pick.cloud[:, 2])))
        self.heights = {obj: float(np.median(t)) for obj, t in tops.items()}
        self.q = {}
        for b in dataset.bimanual:
            self.q.setdefault(b.skill, []).append(np.concatenate([b.q_pre, b.q_eff]))
        self.q = {k: np.array(v) for k, v in self.q.items()}
        self.sweep_steps = sweep_steps
        self._world: CollisionWorld | None = None

    @classmethod
    def load(cls, folder: str | Path) -> DemonstrationModels:
        return cls(SkillDataset.read(folder))

    def has_tau(self, obj: str) -> bool:
        return obj in self.taus

    def sample_tau(
        self, obj: str, cloud: np.ndarray, n: int, seed: int, frame: np.ndarray | None = None
    ) -> np.ndarray:
        """Recorded approaches (in the object's frame) put on the object's frame fitted to its
        cloud, turned and placed in the plane as `frame` (the perceived frame) has it, when
        given: the cloud's principal axis of a partly seen socket was 4 degrees off the perceived
        yaw, more than the insertion's grasp check allows. The height stays the cloud's (a
        lifted object's perceived frame lies below its centre)."""
        if obj not in self.taus:
            raise ValueError(f"no demonstrated pick of '{obj}' (have {sorted(self.taus)})")
        rng = np.random.default_rng(seed)
        fitted = cloud_frame(cloud, self.heights.get(obj))
        if frame is not None:
            frame = np.array(frame, dtype=np.float64)
            frame[2, 3] = fitted[2, 3]
        else:
            frame = fitted
        picks = rng.integers(0, len(self.taus[obj]), n)
        return np.array([frame @ self.taus[obj][i] for i in picks])

    def sample_q(self, skill: str, n: int, seed: int) -> np.ndarray:
        if skill not in self.q:
            raise ValueError(f"no demonstrated skill '{skill}' (have {sorted(self.q)})")
        rng = np.random.default_rng(seed)
        return self.q[skill][rng.integers(0, len(self.q[skill]), n)]

    def biop_distance(
        self, skill: str, q_start: np.ndarray, position: np.ndarray, feature: np.ndarray
    ) -> np.ndarray:
        if self._world is None:
            self._world = CollisionWorld(build_model())
        kind = "box" if feature[0] > 0.5 else "cylinder" if feature[1] > 0.5 else "sphere"
        size = {"box": feature[2:5], "cylinder": feature[2:4], "sphere": feature[2:3]}[kind]
        self._world.set_obstacle(
            "obstacle", Shape(kind, tuple(size), np.asarray(position), np.eye(3))
        )
        q_eff = self.q[skill][:, 12:24].mean(axis=0)
        out = []
        for q12 in np.atleast_2d(q_start):
            best = np.inf
            for s in np.linspace(0.0, 1.0, self.sweep_steps):
                joints = q12 + (q_eff - q12) * s
                q14 = with_grippers(joints, 0.0)
                best = min(best, self._world.distance(q14, "obstacle"))
            out.append(best)
        self._world.remove_obstacle("obstacle")
        return np.array(out)


__all__ = ["DemonstrationModels", "cloud_frame", "make_pose"]
