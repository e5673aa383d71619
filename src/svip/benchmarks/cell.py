"""Cell benchmark: physics steps per second, render-to-cloud time per frame, and the bridge
core's real-time factor when lock-stepped (as fast as it can go) with the camera at its rate."""

from __future__ import annotations

import os
import time

import numpy as np

from svip.cell.bridge import CellBridge
from svip.cell.env import InsertionCell
from svip.perception.camera import DepthCamera
from svip.perception.clouds import perceive
from svip.perception.settings import load_perception_config


def physics_steps_per_second(seconds: float = 2.0) -> tuple[float, float]:
    """(MuJoCo physics steps/s, 50 Hz control steps/s) holding the start command."""
    cell = InsertionCell()
    cell.reset("id", 0)
    command = cell.command
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        cell.step(command)
        n += 1
    control = n / (time.perf_counter() - t0)
    return control * cell.cfg.physics_substeps, control


def render_to_cloud(width: int, height: int, frames: int = 10) -> tuple[float, float, float]:
    """(capture ms, perceive ms, perceive CPU ms) per frame, medians. The CPU time is this
    process's (all its threads): on a machine shared with other jobs it varies less than the
    wall time, which waits for a core."""
    config = load_perception_config()
    cell = InsertionCell()
    cell.reset("xyh-ood", 1)
    capture_ms, perceive_ms, cpu_ms = [], [], []
    with DepthCamera(cell.model, config.camera_at(width, height), config.labels) as camera:
        for _ in range(frames):
            t0 = time.perf_counter()
            frame = camera.capture(cell.data)
            t1, c1 = time.perf_counter(), time.process_time()
            perceive(frame, config)
            t2, c2 = time.perf_counter(), time.process_time()
            capture_ms.append((t1 - t0) * 1e3)
            perceive_ms.append((t2 - t1) * 1e3)
            cpu_ms.append((c2 - c1) * 1e3)
    return float(np.median(capture_ms)), float(np.median(perceive_ms)), float(np.median(cpu_ms))


def lockstep_real_time_factor(sim_seconds: float = 4.0, camera_rate_hz: float = 10.0) -> float:
    """Simulated seconds per wall-clock second, stepping back to back with camera frames."""
    bridge = CellBridge("id", 0)
    try:
        dt = bridge.cell.cfg.control_dt
        steps = int(sim_seconds / dt)
        every = max(1, round(1.0 / (camera_rate_hz * dt)))
        t0 = time.perf_counter()
        for k in range(steps):
            bridge.step()
            if k % every == 0:
                bridge.capture()
        return steps * dt / (time.perf_counter() - t0)
    finally:
        bridge.close()


def run() -> None:
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} (1, 5, 15 min)")
    phys, control = physics_steps_per_second()
    print(f"physics: {phys:,.0f} MuJoCo steps/s ({control:,.0f} control steps/s at 10 substeps)")
    for width, height in ((320, 240), (640, 480)):
        cap, per, cpu = render_to_cloud(width, height)
        print(
            f"render-to-cloud {width}x{height}: capture {cap:.1f} ms + perceive {per:.1f} ms "
            f"= {cap + per:.1f} ms per frame (perceive's CPU time {cpu:.1f} ms)"
        )
    for rate in (0.0001, 10.0):
        rtf = lockstep_real_time_factor(camera_rate_hz=rate)
        label = "no camera" if rate < 1 else f"camera {rate:.0f} Hz"
        print(f"bridge core, lock-stepped ({label}): real-time factor {rtf:.1f}x")
