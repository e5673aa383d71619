"""SViP through the whole node graph as an evaluation agent (`svip eval --ros`): the graph of
config/graphs/cell.yaml is launched once (the bridge lock-stepped, commands beyond the limits
clipped, as in the in-process evaluation); each trial resets the cell (reset_cell) and runs
execute_plan on the planner node; the trial is judged by the bridge's referee
(referee/judge_trial: the goal on the simulator's true state, obstacle contacts, the episode
limit), which no node of the graph reads."""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from svip.evaluation.harness import TrialRecord
from svip.launch import load_graph
from svip_planner.session import GraphSession, step_label, with_parameters


def task_overrides(task: str) -> dict[str, dict]:
    """Node parameters of the graph for a cell task of tasks.yaml: the bridge runs its cell, the
    monitor watches its objects and its skills' effects, the policy runner runs those skills,
    the planner plans with them and knows the task's fixtures (the bin), and the learned
    services serve the completing skill's models (the planner's own are in process)."""
    from svip.cell.setups import setup_names
    from svip.cell.tasks import task_spec

    spec = task_spec(task)
    several = len(spec.skills) > 1  # the combined task: one runner for both skills' policies
    return {
        # it starts in the task's first setup (each trial resets it to its own)
        "sim_bridge": {"task": spec.name, "setup": setup_names(spec.name)[0]},
        "scene_graph_monitor": {
            "objects": [o for o in spec.objects if o not in spec.fixtures],
            "skills": list(spec.skills),
            "fixtures": list(spec.fixtures) or [""],  # the bin is a region there, not an object
        },
        "policy_runner": {"skills": list(spec.skills)} if several else {"skill": spec.skill},
        "planner": {
            "task": spec.name,
            "skills": list(spec.skills),
            "fixtures": list(spec.fixtures) or [""],
        },
        "switching_conditions": {"skill": spec.skill},
        "feasibility": {"skill": spec.skill},
    }


@dataclass
class RosAgent:
    switching: str = "demonstrations"
    dataset: str = "data/skills"  # the skill dataset of svip segment (switching: demonstrations)
    models_dir: str | None = None
    perception: str = "realistic"  # the bridge's perception_profile
    verbose: bool = False
    goal: str | None = None
    regions: tuple[str, ...] = ()
    task: str = ""  # the cell task (tasks.yaml); "": the default task, the graph file's as is
    graph: str = "graphs/cell.yaml"
    log_dir: Path = Path("runs/eval-ros")
    name: str = "SViP (ROS)"
    max_restarts: int | None = None  # per node over the graph's life (None: the graph file's)
    resubmits: int = 1  # a goal sent again after the planner's death (svip_planner.session)
    session: GraphSession | None = field(default=None, init=False)

    def overrides(self) -> dict[str, dict]:
        planner = {"switching": self.switching, "dataset": str(self.dataset)}
        if self.regions:
            planner["regions"] = list(self.regions)
        services = {}  # the learned services serve the planner's models
        if self.models_dir:
            planner["models_dir"] = str(Path(self.models_dir).resolve())
            services["models_dir"] = planner["models_dir"]
        out = {
            "sim_bridge": {
                "mode": "lockstep",
                "on_limit": "clip",
                "perception_profile": self.perception,
            },
            "planner": planner,
            # the monitor judges the steps' sub-goals on the same regions (On socket pad)
            "scene_graph_monitor": {"regions": list(self.regions)} if self.regions else {},
            "switching_conditions": dict(services),
            "feasibility": dict(services),
        }
        for node, params in (task_overrides(self.task) if self.task else {}).items():
            out.setdefault(node, {}).update(params)
        return out

    def start(self) -> None:
        spec = with_parameters(load_graph(self.graph), self.overrides())
        if self.max_restarts is not None:
            spec = replace(spec, max_restarts=self.max_restarts)
        log_dir = Path(self.log_dir) / time.strftime("%Y%m%d-%H%M%S")
        log_dir.mkdir(parents=True, exist_ok=True)
        self.output = (log_dir / "graph.out").open("w")
        self.session = GraphSession(spec, log_dir, output=self.output, resubmits=self.resubmits)
        self.session.start()
        self.session.wait_ready()
        print(f"node graph up (logs in {log_dir})", flush=True)

    def close(self) -> None:
        if self.session is not None:
            self.session.close()
            self.session = None
            self.output.close()

    def say(self, setup: str, seed: int, text: str) -> None:
        if self.verbose:
            print(f"  [{setup} {seed}] {text}", flush=True)

    def run_trial(self, setup: str, seed: int) -> TrialRecord:
        if self.session is None:
            self.start()
        reset = self.session.reset(setup, seed)
        if not reset.success:
            raise RuntimeError(f"reset_cell: {reset.message}")

        def feedback(f) -> None:
            self.say(setup, seed, f"{f.status} {f.step_index + 1}/{f.step_count} {f.message}")

        result = self.session.execute(self.goal or "", seed, on_feedback=feedback)
        verdict = self.session.judge(self.goal or "", self.regions)
        message = result.message
        if not verdict.trial_success:
            message = f"{verdict.reason} ({result.message})"
        return TrialRecord(
            setup,
            seed,
            bool(verdict.trial_success),
            int(result.steps_executed),
            float(result.planning_time),
            [step_label(s) for s in result.executed_plan.steps],
            message,
            int(result.replans),
            control_steps=int(verdict.control_steps),
            sim_time=float(verdict.time),
            obstacle_contacts=list(verdict.obstacle_contacts),
            agent_verdict=bool(result.success),
        )
