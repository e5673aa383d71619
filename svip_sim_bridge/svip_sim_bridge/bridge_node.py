"""The MuJoCo bridge node: the simulated ALOHA cell standing in for the puppet arms.

Publishes /joint_states, /clock, the applied /command, and the top camera's 16UC1 depth (mm),
mono8 labels (the segmentation tool's stand-in), CameraInfo and camera pose. Takes a 50 Hz
action stream (std_msgs/Float64MultiArray, 14 numbers) from learned policies and one
trajectory_msgs/JointTrajectory per arm from motion primitives. Services: reset_cell (setup,
seed), get_cell_status (episode, clock, busy arms) and, for the evaluation only,
referee/judge_trial (svip_msgs/JudgeTrial: the simulator's verdict on a goal, obstacle contacts,
the episode limit; svip.evaluation.referee). No node of the graph calls the referee: on the real
cell it does not exist. A rejected command is logged, reported on ~/rejected, and nothing moves.
Once it serves it announces itself on ~/alive (svip_ros.liveness: the console's watch).

The camera's frames are published as the real camera and segmenter deliver them under the
perception profile of parameter `perception_profile` (perception.yaml's `profiles`: ideal, or
realistic: depth noise, segmentation errors, frames `latency_s` old, stamped when they were
taken), its errors drawn from the seed of each reset; /top/camera_pose is the calibrated pose
the robot holds, not the true one.

mode `realtime`: steps at rate_hz on the wall clock, holding the last target. The steps run in
a loop of the main thread, not on a ROS timer: a timer wakes the node's executor at 50 Hz, and
each wake-up walks every entity of the node (rclpy's wait set made anew), which cost about as
much as the step's messages (docs/decisions.md, "The real-time bridge steps on its main
thread"). The executor spins on a thread of its own and wakes only for requests and commands;
what renders (a reset's frame, a snapshot) is handed to the main thread, whose GL context the
camera's is, and one lock keeps the cell to one thread at a time.
mode `lockstep`: steps only when there is something to do: one step per received action, and
back to back while a trajectory runs; simulated time (/clock) advances only then.

A bridge restarted after its death goes on from the cell's state as its predecessor left it
(svip.cell.bridge_state), not from its setup's start state: the arms do not jump. It saves the
state in its state folder (parameter `state_dir`; '': the one the launcher gives each node,
SVIP_STATE_DIR, a folder of the graph's run) after every reset, every `snapshot_steps` control
steps while it steps, when a lock-stepped bridge goes idle, and every third of
`snapshot_max_age_s` while nothing moves. On start, a saved state of its task written less than
`snapshot_max_age_s` ago is restored (said in the log, with why not otherwise), whatever the
`setup` and `seed` parameters say (they name the first reset's): the same episode, its token
with the restoration's count (`<token>+<n>`, GetCellStatus.episode: the same episode, a bridge
that came back), the arms holding the last applied command, no trajectory running. Its clock
and step counter go on `snapshot_steps + 1` steps past the saved ones, nothing moving: past any
time its predecessor can have published (it saved at most `snapshot_steps` steps before dying),
so that no node sees time go back (which reads as a reset of the cell).
"""

from __future__ import annotations

import contextlib
import math
import os
import queue
import sys
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from svip.cell.bridge import CellBridge
from svip.cell.bridge_state import BridgeState, StateFile, unusable
from svip.control import JointTrajectory
from svip.evaluation.referee import Referee, RefereeSettings
from svip.files import FileError
from svip.launch.supervisor import STATE_DIR_ENV
from svip.perception.settings import load_perception_config
from svip.scene_graph.settings import Region, fixture_regions, load_scene_graph_config
from svip_msgs.srv import GetCellStatus, JudgeTrial, ResetCell, SaveSnapshot
from svip_ros import conversions as conv
from svip_ros.arm_commands import ArmCommandInputs
from svip_ros.cell_topics import CellTopics
from svip_ros.liveness import announce_alive
from svip_ros.node import declare, guarded, guarded_service, serve_main

MODES = ("realtime", "lockstep")
# A camera frame of a scene whose geoms moved less than this since the last render is that
# render again (svip.perception.camera.CameraSettings): the published depth is in whole
# millimetres, 10^4 times coarser, and a still cell (idle, holding) costs no rendering.
STILL_TOLERANCE_M = 1e-7


class BridgeNode(Node):
    def __init__(self) -> None:
        super().__init__("sim_bridge")
        self.episode = uuid.uuid4().hex  # GetCellStatus.episode: another at every reset
        self.life = 0  # how often this episode was restored by a bridge that came back
        p = {
            "setup": declare(self, "setup", "id", "setup of the first reset"),
            "seed": declare(self, "seed", 0, "seed of the first reset"),
            "mode": declare(self, "mode", "realtime", "realtime or lockstep"),
            "rate_hz": declare(self, "rate_hz", 50.0, "control rate (must match the cell)"),
            "camera_rate_hz": declare(self, "camera_rate_hz", 10.0, "camera frames per sim second"),
            "on_limit": declare(self, "on_limit", "reject", "reject or clip commands at limits"),
            "depth_scale": declare(self, "depth_scale", 0.001, "metres per 16UC1 depth unit"),
            "camera_frame": declare(
                self, "camera_frame", "top_camera_optical_frame", "frame of the images"
            ),
            "perception_profile": declare(
                self, "perception_profile", "ideal", "what the camera delivers: ideal, realistic"
            ),
            "idle_camera_period_s": declare(
                self, "idle_camera_period_s", 1.0, "lockstep: camera re-published idle (0: off)"
            ),
            "reset_camera_frames": declare(
                self, "reset_camera_frames", 20, "lockstep: frames at the camera rate after a reset"
            ),
            "referee_service": declare(
                self, "referee_service", "referee/judge_trial", "the referee (evaluation only)"
            ),
            "task": declare(self, "task", "", "the cell task (tasks.yaml; '': the default)"),
            "state_dir": declare(
                self, "state_dir", "", f"where the cell's state is saved ('': ${STATE_DIR_ENV})"
            ),
            "snapshot_steps": declare(
                self, "snapshot_steps", 5, "control steps between saved states (0: none)"
            ),
            "snapshot_max_age_s": declare(
                self, "snapshot_max_age_s", 30.0, "a saved state older than this is not restored"
            ),
            "snapshot_sync_s": declare(
                self, "snapshot_sync_s", 1.0, "saved states are flushed to disk this often"
            ),
        }
        if p["mode"] not in MODES:
            raise ValueError(f"parameter mode must be one of {MODES}, got {p['mode']!r}")
        self.p = p
        perception = load_perception_config()
        camera = replace(perception.camera, still_tolerance_m=STILL_TOLERANCE_M)
        self.bridge = CellBridge(
            p["setup"],
            int(p["seed"]),
            on_limit=p["on_limit"],
            perception=replace(perception, camera=camera),
            task=p["task"] or None,
        )
        self.profile = self.bridge.perception.profile(p["perception_profile"])
        self.camera = self.bridge.trial_camera(self.profile, int(p["seed"]))
        dt = self.bridge.cell.cfg.control_dt
        if abs(1.0 / p["rate_hz"] - dt) > 1e-9:
            raise ValueError(f"rate_hz {p['rate_hz']} differs from the cell's {1 / dt:.1f} Hz")
        self._pending_actions = 0
        self._last_camera_time = -np.inf
        self.referee_settings = RefereeSettings.load()
        task = self.bridge.cell.task
        if task.episode_limit_s is not None:  # the task's own limit (tasks.yaml)
            self.referee_settings = replace(
                self.referee_settings, episode_limit_s=task.episode_limit_s
            )
        self.referee = Referee(self.bridge.cell, self.referee_settings, stop_at_limit=False)
        folder = p["state_dir"] or os.environ.get(STATE_DIR_ENV, "")
        steps = int(p["snapshot_steps"])
        if steps < 0 or not float(p["snapshot_max_age_s"]) > 0:
            raise ValueError("snapshot_steps must be >= 0 and snapshot_max_age_s > 0")
        self.state_file = StateFile(folder, p["snapshot_sync_s"]) if folder and steps else None
        self._steps_unsaved = 0
        self._saved_at = time.monotonic()
        # the cell is touched by one thread at a time (realtime: the step loop, the executor's)
        self._lock = threading.RLock()
        self._main = threading.get_ident()  # the thread of the camera's GL context
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()  # for the main thread (realtime)
        self._closing = False  # the main thread's loop has ended
        restored = self._restore_saved()

        self.topics = CellTopics(self)  # the cell's state and camera frames
        # action and {left,right}/joint_trajectory in; a refused one on ~/rejected
        self.commands = ArmCommandInputs(
            self, self._locked(self.submit_action), self._locked(self.submit_trajectory)
        )
        # what renders runs on the main thread; the rest under the cell's lock
        on_main, locked = self._on_main, self._locked
        self.create_service(
            ResetCell, "reset_cell", guarded_service(self, "reset_cell")(on_main(self.on_reset))
        )
        self.create_service(
            GetCellStatus,
            "get_cell_status",
            guarded_service(self, "get_cell_status")(locked(self.on_status)),
        )
        self.create_service(
            JudgeTrial,
            p["referee_service"],
            guarded_service(self, "judge_trial")(locked(self.on_judge)),
        )
        self.create_service(
            SaveSnapshot,
            "save_snapshot",
            guarded_service(self, "save_snapshot")(on_main(self.on_snapshot)),
        )
        self.period = dt
        self.step_timer = None  # realtime: the main thread's loop steps (serve_realtime)
        if p["mode"] == "lockstep":  # idle, the state is still re-published for late joiners
            self.step_timer = self.create_timer(0.001, guarded(self, "control step")(self.on_tick))
            self.create_timer(0.2, guarded(self, "state")(self.publish_state))
            idle_camera = float(p["idle_camera_period_s"])
            if idle_camera > 0:  # ... and the camera's view, less often (rendering costs)
                self.create_timer(idle_camera, guarded(self, "camera")(self.republish_camera))
        # After a reset a still, lock-stepped cell's camera streams at its rate (wall time) for
        # reset_camera_frames frames, as a real camera does: the first observation of a trial
        # fuses several frames (a realistic segmenter loses the thin peg in a third of them;
        # planned from the one frame of the reset, a third of the graph's trials found no peg
        # and no plan), and waits for the idle re-publishing of one a second otherwise.
        self._fresh_frames = 0
        self.fresh_timer = self.create_timer(
            1.0 / p["camera_rate_hz"], guarded(self, "camera")(self.on_fresh_frame)
        )
        self.fresh_timer.cancel()
        if self.state_file is not None:
            self.create_timer(
                float(p["snapshot_max_age_s"]) / 6,
                guarded(self, "state")(self._locked(self._save_if_still)),
            )
            self.save_state(sync=True)
        self._publish_episode()
        self.alive = announce_alive(self)  # serving: the console watches it (svip_ros.liveness)
        s = self.bridge.status()
        self.get_logger().info(
            f"cell ready: setup {s.setup} seed {s.seed}{restored}, mode {p['mode']}, "
            f"{1 / dt:.0f} Hz, perception {self.profile.name}"
        )

    # -- the saved state (svip.cell.bridge_state) -------------------------------------------
    def _restore_saved(self) -> str:
        """The predecessor's saved state restored when it may be (see the module docstring);
        what was done, for the log line."""
        if self.state_file is None:
            return ""
        log = self.get_logger()
        task = self.bridge.cell.task.name
        try:
            state = self.state_file.read()
        except FileError as exc:
            log.warning(f"the saved cell state cannot be restored: {exc}; starting anew")
            return ""
        if state is None:
            return ""
        why = unusable(state, task, float(self.p["snapshot_max_age_s"]))
        if why:
            log.info(f"not restoring the saved cell state ({self.state_file.path}): {why}")
            return ""
        advance = int(self.p["snapshot_steps"]) + 1
        try:
            self.bridge.restore(state.setup, state.seed, state.physics, state.record, advance)
        except (ValueError, KeyError, TypeError) as exc:
            log.warning(f"the saved cell state ({self.state_file.path}) does not fit: {exc}")
            self.bridge.reset(self.p["setup"], int(self.p["seed"]))
            self._new_trial(int(self.p["seed"]))
            return ""
        self._new_trial(state.seed)
        self.referee.contacts.update(state.contacts)
        self.episode, self.life = state.episode, state.life + 1
        age = time.time() - state.written_at
        log.info(
            f"restored the saved cell state: its predecessor saved it {age:.1f} s ago at "
            f"t={state.time:.2f} s (episode {self.episode}, restoration {self.life}); the arms "
            "hold where they were"
        )
        return f", restored (restoration {self.life})"

    def state(self) -> BridgeState:
        status = self.bridge.status()
        return BridgeState(
            task=self.bridge.cell.task.name,
            setup=status.setup,
            seed=status.seed,
            episode=self.episode,
            life=self.life,
            time=status.time,
            physics=self.bridge.cell.physics_state(),
            record=self.bridge.cell.episode_record(),
            contacts=dict(self.referee.contacts),
            written_at=time.time(),
        )

    def save_state(self, sync: bool = False) -> None:
        if self.state_file is None:
            return
        self.state_file.write(self.state(), sync)
        self._steps_unsaved = 0
        self._saved_at = time.monotonic()

    def _save_if_still(self) -> None:
        """Nothing saved for a third of snapshot_max_age_s (nothing moved): saved again, so
        that a restart finds it fresh (checked every sixth: at most half of it old)."""
        if time.monotonic() - self._saved_at >= float(self.p["snapshot_max_age_s"]) / 3:
            self.save_state()

    # -- commands ---------------------------------------------------------------------------
    def submit_action(self, action: np.ndarray) -> None:
        self.bridge.submit_action(action)
        self._pending_actions += 1
        self._resume()

    def submit_trajectory(self, arm: str, trajectory: JointTrajectory) -> None:
        self.bridge.submit_trajectory(arm, trajectory)
        self._resume()

    def _resume(self) -> None:
        """Lockstep: the step timer runs again (on_tick stops it when there is nothing to do).
        Only a stopped timer is reset: resetting a running one would put its next tick off."""
        if self.step_timer is not None and self.step_timer.is_canceled():
            self.step_timer.reset()

    def _new_trial(self, seed: int) -> None:
        """After a reset or a restore: a new referee (the model may be another variant), the
        trial's camera, nothing queued."""
        self.referee.close()
        self.referee = Referee(self.bridge.cell, self.referee_settings, stop_at_limit=False)
        self.camera = self.bridge.trial_camera(self.profile, int(seed))
        self._pending_actions = 0
        self._last_camera_time = -np.inf

    def on_reset(self, request: ResetCell.Request, response: ResetCell.Response):
        placement = self.bridge.reset(request.setup, int(request.seed))
        self.episode, self.life = uuid.uuid4().hex, 0
        self._new_trial(int(request.seed))
        self.save_state(sync=True)
        self._publish_episode()
        response.success = True
        response.message = f"reset to {placement.name} seed {request.seed}"
        self.get_logger().info(response.message)
        return response

    def on_status(self, _request, response: GetCellStatus.Response):
        s = self.bridge.status()
        response.success = True
        response.setup, response.seed = s.setup, s.seed
        response.control_steps = s.control_steps
        response.time, response.busy_arms = s.time, self.bridge.busy()
        response.episode = self.episode_token()
        response.message = f"t={s.time:.2f} s"
        return response

    def on_judge(self, request: JudgeTrial.Request, response: JudgeTrial.Response):
        """The referee's verdict (evaluation only); a goal it cannot judge is a bad request."""
        task = self.bridge.cell.task
        regions = (
            *load_scene_graph_config().regions,
            *(Region.parse(r) for r in request.regions),
            *fixture_regions(self.bridge.cell.cfg, task.fixtures),  # the task's bin
        )
        self.referee.regions = {r.name: r for r in regions}
        verdict = self.referee.verdict(request.goal or f"(DoneBiOp {task.skill})")
        response.success, response.message = True, verdict.reason
        response.trial_success, response.reason = verdict.success, verdict.reason
        response.goal_holds = verdict.goal_holds
        response.reward, response.max_reward = self.bridge.cell.reward(), verdict.max_reward
        response.obstacle_contacts = verdict.obstacle_contacts
        response.obstacles_upright = verdict.obstacles_upright
        response.control_steps, response.time = verdict.control_steps, verdict.sim_time_s
        response.episode_limit_s = self.referee_settings.episode_limit_s
        return response

    def on_snapshot(self, request: SaveSnapshot.Request, response: SaveSnapshot.Response):
        path = self.bridge.snapshot(
            request.path, request.camera or None, request.width or None, request.height or None
        )
        response.success, response.message = True, f"wrote {path}"
        return response

    # -- stepping ---------------------------------------------------------------------------
    def on_tick(self) -> None:
        """Lockstep's step timer: run what is queued, bounded so services stay responsive."""
        deadline = time.monotonic() + 0.02
        while (self._pending_actions > 0 or self.bridge.busy()) and time.monotonic() < deadline:
            self._pending_actions = max(0, self._pending_actions - 1)
            self.step_once()
        if self._pending_actions == 0 and not self.bridge.busy():
            # nothing queued: the 1 ms timer stops (it kept the executor spinning, about half a
            # core idle) until an action or a trajectory comes (submit_*)
            self.step_timer.cancel()
            if self._steps_unsaved:  # the state the cell rests in
                self.save_state()

    def step_once(self) -> None:
        self.bridge.step()
        self._steps_unsaved += 1
        if self.state_file is not None and self._steps_unsaved >= self.p["snapshot_steps"]:
            self.save_state()
        self.publish_state()
        self.publish_camera()

    def episode_token(self) -> str:
        """GetCellStatus.episode and cell/episode: the episode's token, with the count of its
        restorations by bridges that came back (`<token>+<n>`)."""
        return self.episode if self.life == 0 else f"{self.episode}+{self.life}"

    def _publish_episode(self) -> None:
        """At the start and every reset: the episode's token, the cell's state and a camera
        frame, then (lock-stepped) reset_camera_frames frames at the camera's rate."""
        self.topics.episode(self.episode_token())
        self.publish_state()
        self.publish_camera(force=True)
        if self.p["mode"] == "lockstep" and int(self.p["reset_camera_frames"]) > 0:
            self._fresh_frames = int(self.p["reset_camera_frames"])
            self.fresh_timer.reset()

    def on_fresh_frame(self) -> None:
        """One of the frames after a reset (see reset_camera_frames); a stepping cell
        publishes its own."""
        self._fresh_frames -= 1
        if self._fresh_frames <= 0:
            self.fresh_timer.cancel()
        self.republish_camera()

    def publish_state(self) -> None:
        t = self.bridge.cell.time
        self.topics.clock(t)
        self.topics.joints(t, self.bridge.joint_positions(), self.bridge.joint_velocities())
        self.topics.command(self.bridge.cell.command)

    def republish_camera(self) -> None:
        """Lock-stepped and idle: the camera's view again, for nodes that joined late."""
        if self._pending_actions == 0 and not self.bridge.busy():
            self.publish_camera(force=True)

    def publish_camera(self, force: bool = False) -> None:
        t = self.bridge.cell.time
        if not force and t - self._last_camera_time < 1.0 / self.p["camera_rate_hz"] - 1e-9:
            return
        self._last_camera_time = t
        if self.bridge.frames_lost():  # a world fault of the simulated cell: no frame goes out
            return
        frame = self.camera.capture(self.bridge.capture)
        hdr = conv.header(frame.stamp, self.p["camera_frame"])
        depth_units = np.round(frame.depth / self.p["depth_scale"])
        depth = np.clip(depth_units, 0, 65535).astype(np.uint16)
        h, w = frame.shape
        info = conv.camera_info(frame.K, w, h, hdr)
        self.topics.frame(hdr, depth, frame.labels, info, conv.pose_from_matrix(frame.T_world_cam))

    # -- threads (realtime: the step loop on the main thread, the executor on another) --------
    def _locked(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any) -> Any:
            with self._lock:
                return fn(*args)

        return call

    def _on_main(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        """fn run on the main thread (where the camera's GL context is current), under the
        cell's lock; called from another thread it waits for the main thread's loop to run it
        (its result or its exception)."""

        def call(*args: Any) -> Any:
            if threading.get_ident() == self._main:
                with self._lock:
                    return fn(*args)
            done, out = threading.Event(), {}

            def job() -> None:
                try:
                    with self._lock:
                        out["value"] = fn(*args)
                except BaseException as exc:  # handed to the caller, who raises it
                    out["error"] = exc
                finally:
                    done.set()

            self._jobs.put(job)
            while not done.wait(timeout=0.1):
                if self._closing:  # the main thread's loop has ended: nobody will run it
                    raise RuntimeError("the bridge is shutting down")
            if "error" in out:
                raise out["error"]
            return out["value"]

        return call

    def serve_realtime(self, executor: SingleThreadedExecutor) -> None:
        """The realtime bridge's life: the executor spins on a thread of its own; this thread
        steps the cell every period on the wall clock (as a ROS timer would: a step late by
        more than a period skips the missed ones, none is made up) and runs what is handed to
        it in between, until ROS shuts down or the executor's thread ends."""
        spinner = threading.Thread(target=_spin, args=(executor,), daemon=True)
        spinner.start()
        step = guarded(self, "control step")(self.step_once)
        next_tick = time.monotonic()
        try:
            while rclpy.ok(context=self.context) and spinner.is_alive():
                now = time.monotonic()
                if next_tick > now:
                    try:
                        job = self._jobs.get(timeout=min(next_tick - now, 0.1))
                    except queue.Empty:
                        continue
                    job()
                    continue
                # the next tick, as rcl's timer sets it when it is called (before the step):
                # late by more than a period, the missed ones are skipped
                next_tick += self.period
                if next_tick < now:
                    next_tick += math.ceil((now - next_tick) / self.period) * self.period
                with self._lock:
                    step()
        finally:
            self._closing = True

    def destroy_node(self) -> None:
        if self.state_file is not None:
            self.state_file.close()
        self.bridge.close()
        super().destroy_node()


def _spin(executor: SingleThreadedExecutor) -> None:
    with contextlib.suppress(ExternalShutdownException):
        executor.spin()


def main() -> int:
    """The node made and stepped on this thread (the camera's GL context belongs to the
    thread that made it); lockstep: spun here too, realtime: by a thread of its own
    (BridgeNode.serve_realtime)."""
    rclpy.init(args=sys.argv)
    made: list[BridgeNode] = []
    executor = SingleThreadedExecutor()

    def body() -> None:
        made.append(BridgeNode())
        executor.add_node(made[0])
        if made[0].p["mode"] == "realtime":
            made[0].serve_realtime(executor)
        else:
            executor.spin()

    def cleanup() -> None:
        if rclpy.ok():
            rclpy.shutdown()
        executor.shutdown(timeout_sec=5.0)
        for node in made:
            node.destroy_node()

    return serve_main(body, cleanup)


if __name__ == "__main__":
    raise SystemExit(main())
