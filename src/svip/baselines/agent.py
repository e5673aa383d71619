"""An end-to-end baseline as an evaluation agent (svip.evaluation.harness): from the setup's
reset (the arms at the start pose, the objects placed by (setup, seed)) the policy runs
closed-loop for the whole episode: every control step the current joints and the object clouds
(perceived from the top camera every `camera_period_steps`, held between) go in, the action
goes to the cell (clipped onto the joint and velocity limits, as SViP's policy actions). The
referee (svip.evaluation.referee) judges it as it judges SViP: the trial succeeds when the goal
holds (reward 4, the peg touches the pin) within the one episode limit of every agent, and the
referee ends the episode there. Nothing is planned: sequence length 0, planning time 0."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from svip.baselines.checkpoints import load_baseline
from svip.baselines.runners import make_runner
from svip.baselines.settings import BaselineSettings
from svip.cell.bridge import CellBridge
from svip.cell.setups import setup_objects
from svip.evaluation.harness import TrialRecord
from svip.evaluation.referee import EpisodeLimitReached, Referee, RefereeSettings
from svip.execution.cell import InProcessCell
from svip.perception.profiles import PerceptionProfile

NAMES = {"dp": "DP", "act": "ACT"}


@dataclass
class BaselineAgent:
    runner: Any  # reset(seed), step(proprio, clouds) -> action
    objects: tuple[str, ...]
    referee: RefereeSettings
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
        referee: RefereeSettings | None = None,
    ) -> BaselineAgent:
        """From `svip train --baseline NAME`'s folder (default: baselines.yaml's out/NAME)."""
        settings = settings or BaselineSettings.load()
        referee = referee or RefereeSettings.load()
        folder = Path(folder) if folder is not None else settings.folder(baseline)
        model, manifest = load_baseline(folder, baseline)
        objects = tuple(manifest.get("objects", settings.objects))
        info = {
            "baseline": baseline,
            "checkpoint": str(folder / f"{baseline}.pt"),
            "episode_limit_s": referee.episode_limit_s,
            **{k: manifest.get(k) for k in ("command", "seed", "data_hash", "quick")},
        }
        return cls.from_model(baseline, model, objects, settings, perception, referee, info)

    @classmethod
    def from_model(
        cls,
        baseline: str,
        model: Any,
        objects: tuple[str, ...],
        settings: BaselineSettings,
        perception: PerceptionProfile | None,
        referee: RefereeSettings,
        info: dict[str, Any] | None = None,
    ) -> BaselineAgent:
        """The agent of a model in memory: what load() makes of a checkpoint, and what the
        validation rollouts during training (svip.baselines.validation) run."""
        return cls(
            make_runner(model, objects),
            tuple(objects),
            referee,
            settings.camera_period_steps,
            NAMES[baseline],
            perception,
            dict(info or {}),
        )

    def run_trial(self, setup: str, seed: int) -> TrialRecord:
        bridge = CellBridge(setup, seed, on_limit="clip")
        referee = Referee(bridge.cell, self.referee)
        goal = "(DoneBiOp insert)"  # what the baselines were trained to do
        try:
            # perceived as SViP perceives (evidence across frames: an object a frame missed)
            cell = InProcessCell(
                bridge, profile=self.perception, seed=seed, expected=setup_objects(setup)
            )
            self.runner.reset(seed)
            clouds: list[np.ndarray] = []
            steps, over = 0, ""
            for k in itertools.count():
                if k % self.camera_period_steps == 0:
                    seen = cell.observe()[1].object_clouds
                    clouds = [seen.get(o, np.zeros((0, 3))) for o in self.objects]
                action = self.runner.step(bridge.joint_positions(), clouds)
                bridge.submit_action(action)
                try:
                    bridge.step()
                except EpisodeLimitReached as exc:
                    over = str(exc)
                    break
                steps += 1
                if referee.goal_holds(goal):  # the referee ends a won episode
                    break
            verdict = referee.verdict(goal, over)
            message = (
                f"{verdict.reason}: max reward {verdict.max_reward} in {steps} steps "
                f"({self.runner.chunks} chunks)"
            )
            return TrialRecord(
                setup,
                seed,
                verdict.success,
                0,
                0.0,
                [],
                message,
                control_steps=verdict.control_steps,
                sim_time=verdict.sim_time_s,
                obstacle_contacts=verdict.obstacle_contacts,
            )
        finally:
            referee.close()
            bridge.close()
