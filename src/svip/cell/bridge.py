"""The simulated cell as the bridge node drives it (no ROS here): commands in through the
multiplexer (a policy's action stream, or a trajectory per arm), one control step at a time,
and the top camera's depth and label frames out.

Nothing is applied unchecked: an action or a trajectory that breaks a joint or velocity limit,
has the wrong size or holds NaN raises ValueError before anything moves.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from svip.cell.env import InsertionCell
from svip.cell.setups import Setup
from svip.cell.world_faults import WorldFaults
from svip.control import JointTrajectory
from svip.control.commands import ArmCommands
from svip.control.limits import MAX_TRAJECTORY_S as MAX_TRAJECTORY_S  # its callers import it here
from svip.files import write_atomic
from svip.perception.camera import DepthCamera, Frame
from svip.perception.profiles import PerceptionProfile, TrialCamera
from svip.perception.render import check_picture, render_png
from svip.perception.settings import PerceptionConfig, load_perception_config


@dataclass(frozen=True)
class CellStatus:
    """What the cell itself can tell: its episode, its clock. The task's reward and success
    are the evaluation referee's (svip.evaluation.referee), not the cell's to say."""

    setup: str
    seed: int
    control_steps: int
    time: float


HISTORY_STEPS = 100  # control steps of states kept for delayed frames (2 s at 50 Hz)


class CellBridge:
    def __init__(
        self,
        setup: str = "id",
        seed: int = 0,
        on_limit: str = "reject",
        perception: PerceptionConfig | None = None,
        settle_s: float = 1.0,
        settle_tolerance: float = 0.005,
        limit_slack: float = 0.02,
        task: str | None = None,
    ) -> None:
        """`task`: the cell task of config/tasks.yaml it runs (None: the default, the
        insertion); `setup` is one of that task's setups."""
        self.limit_slack = limit_slack
        self.settle_s = settle_s
        self.settle_tolerance = settle_tolerance
        self.cell = InsertionCell(on_limit=on_limit, task=task)
        self.perception = perception or load_perception_config()
        self._camera: DepthCamera | None = None
        self._camera_model = None
        self._camera_data: mujoco.MjData | None = None
        # (time, qpos) after every control step, for frames taken in the past (latency)
        self._history: deque[tuple[float, np.ndarray]] = deque(maxlen=HISTORY_STEPS)
        self.setup: Setup | None = None
        self.seed = seed
        # world faults scheduled for this episode (the fault benchmark's; None: none)
        self.faults: WorldFaults | None = None
        self.reset(setup, seed)

    def trial_camera(self, profile: PerceptionProfile | None, seed: int) -> TrialCamera:
        """A trial's camera and segmenter (PerceptionConfig.trial_camera) over the objects of
        this cell's task."""
        registry = self.cell.cfg.objects
        labels = [registry.label_of(name) for name in self.cell.task.objects]
        return self.perception.trial_camera(profile, seed, labels)

    # -- episode ----------------------------------------------------------------------------
    def reset(self, setup: str, seed: int) -> Setup:
        """Reset to a seeded setup (ValueError for an unknown setup name)."""
        placement = self.cell.reset(setup, int(seed))
        self.setup, self.seed = placement, int(seed)
        self._hold_command()
        return placement

    def restore(
        self, setup: str, seed: int, physics: np.ndarray, record: dict, advance_steps: int = 0
    ) -> Setup:
        """The episode (setup, seed) as a saved state left it (Cell.restore: its physics, step
        counter, last applied command), the arms holding that command; no trajectory runs.
        ValueError for an unknown setup or a state not of this cell's model."""
        placement = self.reset(setup, seed)
        self.cell.restore(physics, record, advance_steps)
        self._hold_command()
        return placement

    def _hold_command(self) -> None:
        """A new multiplexer holding the cell's applied command; the frames' history anew."""
        # the model's limits (a reset may change the model), trajectories' slack the bridge's
        limits = replace(self.cell.limits, trajectory_slack=self.limit_slack)
        self.commands = ArmCommands(limits, self.cell.command, self.settle_s, self.settle_tolerance)
        self._history.clear()
        self._remember()

    def status(self) -> CellStatus:
        return CellStatus(
            setup=self.setup.name if self.setup else "",
            seed=self.seed,
            control_steps=self.cell.step_count,
            time=self.cell.time,
        )

    # -- commands ---------------------------------------------------------------------------
    def submit_action(self, action: np.ndarray) -> None:
        """Queue a 14-number action for the next step (checked against the limits now)."""
        if self.faults is not None:  # a stalled stream: the arms hold still
            action = self.faults.action(self.cell.time, action, self.cell.command)
        self.commands.submit_action(action, self.cell.command)

    def submit_trajectory(self, arm: str, trajectory: JointTrajectory) -> None:
        """Queue a trajectory (6 joints, or 6 joints + gripper) for `arm`, starting now,
        checked as a whole against the limits (svip.control.limits: joint ranges, waypoints
        just past them clipped, velocity limits step by step, at most MAX_TRAJECTORY_S)."""
        self.commands.submit_trajectory(arm, trajectory, self.cell.time, self.cell.command)

    def busy(self) -> list[str]:
        """Arms with a trajectory still running, or still settling onto its last point
        (at most `settle_s` after it ended, until within `settle_tolerance` rad)."""
        return self.commands.busy(self.cell.time, self.cell.qpos(), self.cell.command)

    def step(self) -> int:
        """One control step toward the multiplexer's target; returns the reward."""
        reward = self.cell.step(self.commands.target(self.cell.time + self.cell.cfg.control_dt))
        if self.faults is not None:
            self.faults.after_step(self.cell)
        self._remember()
        return reward

    def _remember(self) -> None:
        self._history.append((self.cell.time, self.cell.data.qpos.copy()))

    # -- sensing ----------------------------------------------------------------------------
    def joint_positions(self) -> np.ndarray:
        return self.cell.qpos()

    def joint_velocities(self) -> np.ndarray:
        return self.cell.qvel()

    def frames_lost(self) -> bool:
        """Whether the camera delivers no frame now (a world fault): nothing is published,
        and the in-process cell waits for one."""
        return self.faults is not None and self.faults.frames_lost(self.cell.time)

    def capture_color(self) -> np.ndarray:
        """The perception camera's colour image of the scene now (H, W, 3) uint8 RGB."""
        return self._perception_camera().render_color(self.cell.data)

    def capture(self, age_s: float = 0.0) -> Frame:
        """Depth and labels from the perception camera (its renderer follows model changes):
        of the scene now, or as it was `age_s` ago (the last control step at or before then;
        the reset state for times before the reset), stamped with that time."""
        camera = self._perception_camera()
        if age_s < 0:
            raise ValueError(f"capture: age_s must be >= 0, got {age_s}")
        if age_s == 0:
            return camera.capture(self.cell.data)
        # the past state is posed in a data of its own: the simulation's is never touched
        when = self.cell.time - age_s + 1e-9
        t, qpos = next(((t, q) for t, q in reversed(self._history) if t <= when), self._history[0])
        past = self._camera_data
        past.qpos[:], past.time = qpos, t
        mujoco.mj_kinematics(self.cell.model, past)
        mujoco.mj_camlight(self.cell.model, past)
        return camera.capture(past)

    def _perception_camera(self) -> DepthCamera:
        """The perception camera of the current model (remade after a reset changed it)."""
        if self._camera is None or self._camera_model is not self.cell.model:
            self.close()
            self._camera = DepthCamera(
                self.cell.model, self.perception.camera, self.perception.labels
            )
            self._camera_model = self.cell.model
            self._camera_data = mujoco.MjData(self.cell.model)
        return self._camera

    def snapshot(
        self,
        path: str,
        camera: str | None = None,
        width: int | None = None,
        height: int | None = None,
    ) -> Path:
        """A PNG of the scene now (written to a temporary file, then renamed into place).
        ValueError for an empty path or one not ending in .png, an unknown camera, a size
        beyond MAX_PICTURE_SIDE, or a path that cannot be written (a folder, no permission)."""
        picture = self.perception.picture
        if not path:
            raise ValueError("snapshot: empty path")
        if Path(path).suffix.lower() != ".png":
            raise ValueError(f"snapshot: the file must end in .png, got '{Path(path).name}'")
        camera = camera or picture.camera
        width, height = width or picture.width, height or picture.height
        check_picture(self.cell.model, camera, width, height)  # before any folder is made
        try:
            return write_atomic(
                path,
                lambda tmp: render_png(self.cell.model, self.cell.data, camera, tmp, width, height),
            )
        except OSError as exc:
            raise ValueError(f"snapshot: cannot write '{path}': {exc.strerror or exc}") from exc

    def close(self) -> None:
        if self._camera is not None:
            self._camera.close()
            self._camera = None


__all__ = ["CellBridge", "CellStatus"]
