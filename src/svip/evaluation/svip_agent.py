"""SViP as an evaluation agent: perceive, plan, execute, replan, in the simulated cell, judged
by the referee (svip.evaluation.referee), which alone reads the simulator's truth."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from svip.cell.bridge import CellBridge
from svip.cell.setups import setup_objects
from svip.evaluation.harness import TrialRecord
from svip.evaluation.referee import EpisodeLimitReached, Referee, RefereeSettings
from svip.execution.cell import InProcessCell, PolicyStepper
from svip.execution.executive import ExecutionResult, Executive
from svip.perception.profiles import PerceptionProfile
from svip.planning.model_set import SkillModelSet
from svip.planning.streams import SkillModels
from svip.planning.tamp import SViPPlanner
from svip.skills.effects import SkillEffect
from svip.skills.registry import SkillRegistry


@dataclass
class SViPAgent:
    planner: SViPPlanner
    policies: Mapping[str, PolicyStepper]  # skill -> its policy (svip.execution.skill_policies)
    effects: Mapping[str, SkillEffect]
    goal: str | None = None
    perception: PerceptionProfile | None = None  # None: ideal
    verbose: bool = False
    name: str = "SViP"
    referee: RefereeSettings = field(default_factory=RefereeSettings.load)
    task: str | None = None  # the cell task of tasks.yaml (None: the default, the insertion)
    # The fault benchmark's: given each trial's cell and seed (before anything runs), it may
    # schedule world faults in the cell (svip.cell.world_faults) and returns what hears the
    # executive's event log (when to strike is read there, as the node faults' from feedback)
    inject: Callable[[CellBridge, int], Callable[[str], None]] | None = None

    @classmethod
    def from_models(
        cls,
        models: SkillModels | SkillModelSet,
        policies: Mapping[str, PolicyStepper],
        effects: Mapping[str, SkillEffect],
        registry: SkillRegistry,
        **kw,
    ) -> SViPAgent:
        """The agent of planner.yaml's planner (its skills looked up in `registry`)."""
        return cls(SViPPlanner.from_config(models, registry), policies, effects, **kw)

    def run_trial(self, setup: str, seed: int) -> TrialRecord:
        bridge = CellBridge(setup, seed, on_limit="clip", task=self.task)
        referee = Referee(bridge.cell, self.referee, self.planner.all_regions())
        goal = self.goal or self.planner.config["goal"]
        try:
            hears = [] if self.inject is None else [self.inject(bridge, seed)]
            if self.verbose:
                hears.append(lambda t: print(f"  [{setup} {seed}] {t}", flush=True))

            def tell(text: str) -> None:
                for hear in hears:
                    hear(text)

            say = tell if hears else None
            cell = InProcessCell(
                bridge, profile=self.perception, seed=seed, on_event=say,
                expected=setup_objects(setup, self.task),
            )  # fmt: skip
            executive = Executive(
                self.planner, cell, self.policies, on_event=say, effects=self.effects
            )
            result, over = ExecutionResult(False, ""), ""
            try:
                # the executive plans within the referee's planning limit (the task's own)
                executive.run(
                    goal=self.goal,
                    seed=seed,
                    time_limit=self.referee.planning_limit_s,
                    result=result,
                )
            except EpisodeLimitReached as exc:  # the referee stopped the clock
                over = str(exc)
            verdict = referee.verdict(goal, over)
            message = result.message if verdict.success else f"{verdict.reason} ({result.message})"
            return TrialRecord(
                setup,
                seed,
                verdict.success,
                result.sequence_length,
                result.planning_time,
                result.plans[-1].skeleton() if result.plans else [],
                message,
                result.replans,
                control_steps=verdict.control_steps,
                sim_time=verdict.sim_time_s,
                obstacle_contacts=verdict.obstacle_contacts,
                agent_verdict=bool(result.success),
                plans=[p.skeleton() for p in result.plans],
            )
        finally:
            referee.close()
            bridge.close()
