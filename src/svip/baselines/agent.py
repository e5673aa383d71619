"""An end-to-end baseline as an evaluation agent (svip.evaluation.harness): from the setup's
reset (the arms at the start pose, the objects placed by (setup, seed)) the policy runs
closed-loop for the whole episode: every control step the current joints and the object clouds
(perceived from the top camera every `camera_period_steps`, held between) go in, the action
goes to the cell (clipped onto the joint and velocity limits, as SViP's policy actions). A trial
succeeds when reward 4 (the peg touches the pin) is reached within `episode_steps` (the
demonstrations' length, PROTOCOL.md). Nothing is planned: sequence length 0, planning time 0."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from svip.baselines.checkpoints import load_baseline
from svip.baselines.runners import make_runner
from svip.baselines.settings import BaselineSettings
from svip.cell.bridge import CellBridge
from svip.evaluation.harness import TrialRecord
from svip.perception.clouds import perceive
from svip.perception.profiles import PerceptionProfile

NAMES = {"dp": "DP", "act": "ACT"}


@dataclass
class BaselineAgent:
    runner: Any  # reset(seed), step(proprio, clouds) -> action
    objects: tuple[str, ...]
    episode_steps: int
    camera_period_steps: int = 5
    name: str = "baseline"
    perception: PerceptionProfile | None = None  # None: ideal
    info: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def load(
        cls,
        baseline: str,
        folder: str | Path | None = None,
        settings: BaselineSettings | None = None,
        perception: PerceptionProfile | None = None,
    ) -> BaselineAgent:
        """From `svip train --baseline NAME`'s folder (default: baselines.yaml's out/NAME)."""
        settings = settings or BaselineSettings.load()
        folder = Path(folder) if folder is not None else settings.folder(baseline)
        model, manifest = load_baseline(folder, baseline)
        objects = tuple(manifest.get("objects", settings.objects))
        info = {
            "baseline": baseline,
            "checkpoint": str(folder / f"{baseline}.pt"),
            "episode_steps": settings.episode_steps,
            **{k: manifest.get(k) for k in ("command", "seed", "data_hash", "quick")},
        }
        return cls(
            make_runner(model, objects),
            objects,
            settings.episode_steps,
            settings.camera_period_steps,
            NAMES[baseline],
            perception,
            info,
        )

    def run_trial(self, setup: str, seed: int) -> TrialRecord:
        bridge = CellBridge(setup, seed, on_limit="clip")
        try:
            camera = bridge.perception.trial_camera(self.perception, seed)
            self.runner.reset(seed)
            clouds: list[np.ndarray] = []
            steps = 0
            for k in range(self.episode_steps):
                if k % self.camera_period_steps == 0:
                    seen = perceive(camera.capture(bridge.capture), bridge.perception).object_clouds
                    clouds = [seen.get(o, np.zeros((0, 3))) for o in self.objects]
                action = self.runner.step(bridge.joint_positions(), clouds)
                bridge.submit_action(action)
                bridge.step()
                steps += 1
                if bridge.cell.success:
                    break
            success = bool(bridge.cell.success)
            message = (
                f"max reward {bridge.cell.max_reward} in {steps} steps "
                f"({self.runner.chunks} chunks)"
            )
            return TrialRecord(setup, seed, success, 0, 0.0, [], message)
        finally:
            bridge.close()
