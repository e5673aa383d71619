"""`svip eval --setup NAME`: seeded rollouts of SViP (perceive, plan, execute, replan) on the
simulated cell, with the metrics of docs/evaluation.md. The options are `svip eval`'s
(svip.commands.eval_skill.add_arguments), which hands a run without --skill to `run` here."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from svip.evaluation.harness import markdown, run_trials, write_json
from svip.files import write_text_atomic
from svip.planning.ablation import parse_ablations


def parse_region(text: str):
    """NAME:X,Y,HALF_X,HALF_Y -> a scene-graph Region on the table surface."""
    from svip.scene_graph.settings import Region

    try:
        return Region.parse(text)
    except ValueError as exc:
        raise ValueError(f"--{exc}") from None


def _ros_agent(args: argparse.Namespace):
    """The node graph as the agent. Imported here only: the core imports no ROS, the
    svip_planner package (ROS) does."""
    import importlib

    from svip.planning.assembly import PlannerSources

    sources = PlannerSources(args.switching, dataset=Path(args.skills) if args.skills else None)
    dataset = sources.skill_dataset() if args.switching == "demonstrations" else sources.dataset
    agent = importlib.import_module("svip_planner.ros_agent").RosAgent(
        switching=args.switching,
        dataset=str(dataset.resolve()),
        models_dir=args.models,
        perception=args.perception,
        verbose=args.verbose,
        goal=getattr(args, "goal", None) or task_goal(args),
        regions=tuple(getattr(args, "region", None) or ()),
        task=task_of(args).name if getattr(args, "task", None) else "",
    )
    for region in agent.regions:
        parse_region(region)  # a bad region is an error before the graph starts
    try:
        agent.start()
    except (RuntimeError, TimeoutError) as exc:
        agent.close()
        raise ValueError(f"node graph: {exc}") from exc
    return agent


def _baseline_agent(args: argparse.Namespace):
    """An end-to-end baseline (svip.baselines) as the agent."""
    from svip.baselines.agent import BaselineAgent
    from svip.baselines.settings import BaselineSettings
    from svip.learning.fitting import use_configured_threads

    if getattr(args, "ros", False):
        raise ValueError("--ros runs SViP's node graph; the baselines run in process")
    use_configured_threads()
    settings = BaselineSettings.load()
    folder = settings.folder(args.agent, getattr(args, "baselines", None))
    referee = referee_settings(args)
    return BaselineAgent.load(
        args.agent, folder, settings, perception=_profile(args), referee=referee
    )


def _profile(args: argparse.Namespace):
    """The perception profile of --perception (perception.yaml's profiles)."""
    from svip.perception.settings import load_perception_config

    return load_perception_config().profile(args.perception)


def referee_settings(args: argparse.Namespace):
    """evaluation.yaml's referee, with --episode-limit if given (one limit for every agent)."""
    import dataclasses

    from svip.evaluation.referee import RefereeSettings

    settings = RefereeSettings.load()
    limit = getattr(args, "episode_limit", None)
    if limit is None:  # the task's own limit (tasks.yaml), else evaluation.yaml's
        own = task_of(args).episode_limit_s
        return settings if own is None else dataclasses.replace(settings, episode_limit_s=own)
    if not limit > 0:
        raise ValueError(f"--episode-limit must be > 0 seconds, got {limit}")
    return dataclasses.replace(settings, episode_limit_s=float(limit))


def task_of(args: argparse.Namespace):
    """The cell task of --task (tasks.yaml; None: the default task, the insertion)."""
    from svip.cell.tasks import task_spec

    return task_spec(getattr(args, "task", None))


def task_goal(args: argparse.Namespace) -> str | None:
    """The goal of a task named by --task: the goal its setup brings (setups_combined.yaml),
    else its skills done (None without --task: planner.yaml's default)."""
    from svip.cell.setups import setup_goal

    if not getattr(args, "task", None):
        return None
    task = task_of(args)
    goal = setup_goal(args.setup, task.name)
    if goal is not None:
        return goal
    done = [f"(DoneBiOp {s})" for s in task.skills]
    return done[0] if len(done) == 1 else f"(and {' '.join(done)})"


def task_regions(args: argparse.Namespace) -> tuple:
    """The named regions of the run: --region's, then the task's fixtures' (the bin)."""
    from svip.cell.cell_config import cell_config
    from svip.scene_graph.settings import fixture_regions

    given = tuple(parse_region(r) for r in getattr(args, "region", None) or ())
    return (*given, *fixture_regions(cell_config(), task_of(args).fixtures))


def build_agent(args: argparse.Namespace):
    """The agent `svip eval` runs: SViP in process or through the graph (--ros), or a baseline."""
    from svip.cell.tasks import default_task_name

    ablations = parse_ablations(getattr(args, "ablate", None) or ())
    if ablations and (getattr(args, "agent", "svip") != "svip" or getattr(args, "ros", False)):
        raise ValueError("--ablate takes parts out of SViP run in process (not --ros, --agent)")
    task = task_of(args)
    if task.name != default_task_name() and getattr(args, "agent", "svip") != "svip":
        raise ValueError(
            f"--task {task.name}: the baselines are trained on {default_task_name()} only"
        )
    if getattr(args, "agent", "svip") != "svip":
        return _baseline_agent(args)
    if getattr(args, "ros", False):
        return _ros_agent(args)
    from svip.evaluation.svip_agent import SViPAgent
    from svip.execution.skill_policies import SkillPolicies
    from svip.learning.fitting import use_configured_threads
    from svip.planning.assembly import PlannerSources, build_planner, planner_effects

    use_configured_threads()  # the generators and the policy sample in this process
    sources = PlannerSources(
        switching=args.switching,
        models_dir=Path(args.models) if args.models else None,
        dataset=Path(args.skills) if args.skills else None,
        ablations=ablations,
        # a task named: the planner plans with the skills it judges
        skills=task.skills if getattr(args, "task", None) else (),
    )
    planner = build_planner(sources)
    effects = planner_effects(planner)
    policies = SkillPolicies(sources.models_dirs())  # each loaded when a plan first runs it
    agent = SViPAgent(
        planner,
        policies,
        effects,
        goal=getattr(args, "goal", None) or task_goal(args),
        perception=_profile(args),
        verbose=args.verbose,
        referee=referee_settings(args),
        task=task.name,
    )
    agent.planner.regions = task_regions(args)
    return agent


def run(args: argparse.Namespace) -> int:
    if args.trials <= 0:
        print("svip eval: --trials must be positive")
        return 2
    try:
        agent = build_agent(args)
        if getattr(args, "goal", None) and hasattr(agent, "planner"):  # checked before any trial
            from svip.cell.bridge import CellBridge
            from svip.execution.cell import InProcessCell

            bridge = CellBridge(args.setup, args.seed, on_limit="clip", task=task_of(args).name)
            try:
                agent.planner.check_goal(args.goal, InProcessCell(bridge).observe()[0])
            finally:
                bridge.close()
    except (ValueError, FileNotFoundError) as exc:
        print(f"svip eval: {exc}")
        return 2
    try:
        seeds = range(args.seed, args.seed + args.trials)
        summary = run_trials(agent, args.setup, seeds, progress=sys.stderr.isatty())
        summary["episode_limit_s"] = referee_settings(args).episode_limit_s
        summary["perception"] = args.perception
        summary["task"] = task_of(args).name
        if getattr(agent, "info", None):  # a baseline's checkpoint and episode limit
            summary["agent_info"] = agent.info
        summary["ablate"] = list(parse_ablations(getattr(args, "ablate", None) or ()))
    finally:
        if hasattr(agent, "close"):  # the node graph of --ros
            agent.close()
    table = markdown([summary])
    print(table, end="")
    if args.json:
        write_json(args.json, summary)
        md = args.md or str(Path(args.json).with_suffix(".md"))
        write_text_atomic(md, table)
        print(f"wrote {args.json} and {md}")
    elif args.md:
        write_text_atomic(args.md, table)
    return 0
