"""SViP as an evaluation agent: perceive, plan, execute, replan, in the simulated cell."""

from __future__ import annotations

from dataclasses import dataclass

from svip.cell.bridge import CellBridge
from svip.evaluation.harness import TrialRecord
from svip.execution.cell import InProcessCell, PolicyStepper
from svip.execution.executive import Executive
from svip.perception.profiles import PerceptionProfile
from svip.planning.streams import SkillModels
from svip.planning.tamp import SViPPlanner


@dataclass
class SViPAgent:
    planner: SViPPlanner
    policies: dict[str, PolicyStepper]
    goal: str | None = None
    perception: PerceptionProfile | None = None  # None: ideal
    verbose: bool = False
    name: str = "SViP"

    @classmethod
    def from_models(cls, models: SkillModels, policies: dict[str, PolicyStepper], **kw):
        return cls(SViPPlanner.from_config(models), policies, **kw)

    def run_trial(self, setup: str, seed: int) -> TrialRecord:
        bridge = CellBridge(setup, seed, on_limit="clip")
        try:
            cell = InProcessCell(bridge, profile=self.perception, seed=seed)
            say = (lambda t: print(f"  [{setup} {seed}] {t}", flush=True)) if self.verbose else None
            executive = Executive(self.planner, cell, self.policies, on_event=say)
            result = executive.run(goal=self.goal, seed=seed)
            plan = result.plans[-1].skeleton() if result.plans else []
            success = bool(cell.task_success())
            if self.goal:  # every atom of the goal, in the scene as perceived at the end
                scene, _ = cell.observe()
                success = self.planner.goal_holds(self.goal, scene, lambda _a: cell.task_success())
            return TrialRecord(
                setup,
                seed,
                success,
                result.sequence_length,
                result.planning_time,
                plan,
                result.message,
                result.replans,
            )
        finally:
            bridge.close()
