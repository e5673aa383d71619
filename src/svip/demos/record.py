"""Recording scripted demonstrations as the robot would: joint states and commands every step,
and at the camera rate the top camera's depth and labels plus what perception makes of them
(object centres p_O, gripper centres p_H, segmented clouds). Nothing recorded comes from the
simulator's object state. Each bag's metadata `extra` names its task (config/tasks.yaml)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from svip.action_layout import gripper_values
from svip.bags import EpisodeWriter
from svip.bags.episode import GripperSample, ObjectSample
from svip.cell.env import Cell
from svip.cell.tasks import TaskSpec
from svip.demos.scripted import run_episode
from svip.perception.camera import DepthCamera
from svip.perception.clouds import Perception, perceive
from svip.perception.labels import label_names
from svip.perception.noise import noisy_frame
from svip.perception.settings import PerceptionConfig, load_perception_config


@dataclass(frozen=True)
class RecordedEpisode:
    seed: int
    success: bool
    path: Path | None  # None when the episode failed and its bag was discarded
    failure: str | None
    steps: int
    seconds: float


def perceived_objects(seen: Perception) -> dict[str, ObjectSample]:
    out = {}
    for name, centre in seen.object_centres.items():
        if centre is not None:
            out[name] = ObjectSample(
                position=centre,
                half_extents=seen.object_half_extents[name],
                yaw=seen.object_yaw[name],
                num_points=len(seen.object_clouds[name]),
            )
    return out


def perceived_grippers(seen: Perception, qpos: np.ndarray) -> dict[str, GripperSample]:
    openings = gripper_values(qpos)
    return {
        arm: GripperSample(position=centre, opening=openings[arm])
        for arm, centre in seen.gripper_centres.items()
        if centre is not None
    }


class StepRecorder:
    """Records the cell's state after each control step into an open EpisodeWriter, as a
    step hook (`on_step(step, action, reward)`): joint states, the command and the reward
    every step, and when the writer's rates want them the top camera's frame (with the depth
    noise model when `noise`, drawn from `seed`) and what perception makes of it. `seen` is
    the latest perception."""

    def __init__(
        self,
        cell: Cell,
        camera: DepthCamera,
        writer: EpisodeWriter,
        config: PerceptionConfig,
        noise: bool,
        seed: int,
    ) -> None:
        self.cell, self.camera, self.writer = cell, camera, writer
        self.config, self.noise = config, noise
        self.rng = np.random.default_rng(seed)
        self.seen: Perception | None = None

    def __call__(self, _step: int, action: np.ndarray, reward: int) -> None:
        cell, writer = self.cell, self.writer
        t, qpos = cell.time, cell.qpos()
        objects, grippers = {}, {}
        if writer.camera_due(t) or writer.cloud_due(t):
            frame = self.camera.capture(cell.data)
            if self.noise:
                frame = noisy_frame(frame, self.config.noise, self.rng)
            seen = self.seen = perceive(frame, self.config)
            objects, grippers = perceived_objects(seen), perceived_grippers(seen, qpos)
            writer.write_camera(t, frame.depth, frame.labels, frame.K, frame.T_world_cam)
            if writer.cloud_due(t):
                writer.write_cloud(t, seen.scene_cloud, seen.labels)
        writer.write_step(t, qpos, action, objects, grippers, float(reward), cell.qvel())


class CellRecorder:
    """One cell of a task (None: the default task) in reject mode, and its top camera (one GL
    context, made again when a reset changed the cell's model), for recording episodes."""

    def __init__(
        self,
        noise: bool = False,
        config: PerceptionConfig | None = None,
        task: str | TaskSpec | None = None,
    ) -> None:
        self.config = config or load_perception_config()
        self.noise = noise
        self.cell = Cell(task=task)
        self._camera: DepthCamera | None = None

    def camera(self) -> DepthCamera:
        if self._camera is None or self._camera.model is not self.cell.model:
            self.close()
            self._camera = DepthCamera(self.cell.model, self.config.camera, self.config.labels)
        return self._camera

    def close(self) -> None:
        if self._camera is not None:
            self._camera.close()
            self._camera = None


class DemoRecorder(CellRecorder):
    """Runs and records scripted episodes of one task."""

    def record(self, setup: str, seed: int, path: Path) -> RecordedEpisode:
        writer = EpisodeWriter(
            path,
            setup=setup,
            seed=seed,
            label_names=label_names(self.cell.cfg.objects),
            extra={"task": self.cell.task.name},
        )
        with writer:
            self.cell.reset(setup, seed, stream="demonstrations")
            on_step = StepRecorder(self.cell, self.camera(), writer, self.config, self.noise, seed)
            result = run_episode(self.cell, setup, seed, on_step=on_step)
            writer.set_success(result.success)
            if not result.success:
                writer.discard()
        return RecordedEpisode(
            seed=seed,
            success=result.success,
            path=path if result.success else None,
            failure=result.failure,
            steps=len(result.actions),
            seconds=result.wall_time,
        )
