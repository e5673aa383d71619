"""The simulated cell as the bridge node drives it (no ROS here): commands in through the
multiplexer (a policy's action stream, or a trajectory per arm), one control step at a time,
and the top camera's depth and label frames out.

Nothing is applied unchecked: an action or a trajectory that breaks a joint or velocity limit,
has the wrong size or holds NaN raises ValueError before anything moves.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from svip.action_layout import ARM_BLOCK_SIZE, ARM_DOF, ARM_JOINTS
from svip.cell.env import InsertionCell
from svip.cell.setups import Setup
from svip.control import CommandMux, JointTrajectory
from svip.control.mux import check_arm_dof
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
# The longest trajectory accepted: far longer than any planned motion (a few seconds), short
# enough to check step by step at once (a trajectory of 2^31 s asked for 800 GiB of ticks).
MAX_TRAJECTORY_S = 600.0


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
        self.mux = CommandMux(self.cell.command)
        self._settling: dict[str, float] = {}
        self._history.clear()
        self._remember()
        return placement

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
        self.mux.set_action(self.cell.checked_command(action))

    def submit_trajectory(self, arm: str, trajectory: JointTrajectory) -> None:
        """Queue a trajectory (6 joints, or 6 joints + gripper) for `arm`, starting now.

        Every waypoint must lie within the joint limits (waypoints at most `limit_slack` rad
        beyond are clipped onto them), the timing must respect the velocity limits (the
        sampled targets are checked step by step before it is accepted), and it may last at
        most MAX_TRAJECTORY_S.
        """
        if arm not in ARM_JOINTS:
            raise ValueError(f"arm must be 'left' or 'right', got {arm!r}")
        check_arm_dof(arm, trajectory)
        if trajectory.duration > MAX_TRAJECTORY_S:
            raise ValueError(
                f"trajectory for {arm}: lasts {trajectory.duration:.6g} s, longer than "
                f"{MAX_TRAJECTORY_S:.0f} s"
            )
        layout = self.cell.arms[arm]
        joints = trajectory.positions[:, :ARM_DOF]
        slack = self.limit_slack  # e.g. a start taken from measured positions, just past a limit
        beyond = (joints < layout.lower - slack) | (joints > layout.upper + slack)
        outside = np.flatnonzero(np.any(beyond, axis=0))
        if outside.size:
            name = self.cell.cfg.arm_joints[int(outside[0])]
            raise ValueError(f"trajectory for {arm}: {name} leaves its joint range")
        if np.any((joints < layout.lower) | (joints > layout.upper)):
            positions = trajectory.positions.copy()
            positions[:, :ARM_DOF] = np.clip(joints, layout.lower, layout.upper)
            trajectory = JointTrajectory(trajectory.times, positions)
        if trajectory.dof == ARM_BLOCK_SIZE:
            g = trajectory.positions[:, ARM_DOF]
            if np.any((g < 0) | (g > 1)):
                raise ValueError(f"trajectory for {arm}: gripper values must lie in [0, 1]")
        dt = self.cell.cfg.control_dt
        ticks = np.arange(0.0, trajectory.duration + dt, dt)
        samples = np.stack(
            [
                np.interp(ticks, trajectory.times, trajectory.positions[:, j])
                for j in range(ARM_DOF)
            ],
            axis=1,
        )  # trajectory.sample at every tick
        previous = self.cell.command[ARM_JOINTS[arm]]
        steps = np.abs(np.diff(np.vstack([previous, samples]), axis=0))
        allowed = self.cell.velocity_limits * dt + self.cell.cfg.limit_tolerance
        if np.any(steps > allowed):
            k, j = np.argwhere(steps > allowed)[0]
            raise ValueError(
                f"trajectory for {arm}: {self.cell.cfg.arm_joints[j]} would move "
                f"{steps[k, j]:.4f} rad in one step at t={ticks[k]:.2f} s "
                f"(limit {allowed[j]:.4f}); slow it down"
            )
        self.mux.set_trajectory(arm, trajectory, self.cell.time)
        self._settling[arm] = self.cell.time + trajectory.duration + self.settle_s

    def busy(self) -> list[str]:
        """Arms with a trajectory still running, or still settling onto its last point
        (at most `settle_s` after it ended, until within `settle_tolerance` rad)."""
        t = self.cell.time
        running = self.mux.busy(t)
        for arm in running:
            self._settling[arm] = t + self.settle_s
        for arm, until in list(self._settling.items()):
            if arm in running:
                continue
            error = np.abs(self.cell.qpos()[ARM_JOINTS[arm]] - self.cell.command[ARM_JOINTS[arm]])
            if t >= until or error.max() < self.settle_tolerance:
                del self._settling[arm]
        return sorted(set(running) | set(self._settling))

    def step(self) -> int:
        """One control step toward the multiplexer's target; returns the reward."""
        reward = self.cell.step(self.mux.target(self.cell.time + self.cell.cfg.control_dt))
        self._remember()
        return reward

    def _remember(self) -> None:
        self._history.append((self.cell.time, self.cell.data.qpos.copy()))

    # -- sensing ----------------------------------------------------------------------------
    def joint_positions(self) -> np.ndarray:
        return self.cell.qpos()

    def joint_velocities(self) -> np.ndarray:
        return self.cell.qvel()

    def capture(self, age_s: float = 0.0) -> Frame:
        """Depth and labels from the perception camera (its renderer follows model changes):
        of the scene now, or as it was `age_s` ago (the last control step at or before then;
        the reset state for times before the reset), stamped with that time."""
        if self._camera is None or self._camera_model is not self.cell.model:
            self.close()
            self._camera = DepthCamera(
                self.cell.model, self.perception.camera, self.perception.labels
            )
            self._camera_model = self.cell.model
            self._camera_data = mujoco.MjData(self.cell.model)
        if age_s < 0:
            raise ValueError(f"capture: age_s must be >= 0, got {age_s}")
        if age_s == 0:
            return self._camera.capture(self.cell.data)
        # the past state is posed in a data of its own: the simulation's is never touched
        when = self.cell.time - age_s + 1e-9
        t, qpos = next(((t, q) for t, q in reversed(self._history) if t <= when), self._history[0])
        past = self._camera_data
        past.qpos[:], past.time = qpos, t
        mujoco.mj_kinematics(self.cell.model, past)
        mujoco.mj_camlight(self.cell.model, past)
        return self._camera.capture(past)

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
