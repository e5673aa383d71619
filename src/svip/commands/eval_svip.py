"""`svip eval --setup NAME`: seeded rollouts of SViP (perceive, plan, execute, replan) on the
simulated cell, with the metrics of PROTOCOL.md. The options are `svip eval`'s
(svip.commands.eval_skill.add_arguments), which hands a run without --skill to `run` here."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from svip.config import load_yaml
from svip.evaluation.harness import markdown, run_trials, write_json
from svip.files import write_text_atomic
from svip.planning.ablation import ablate, parse_ablations

SWITCHING = ("learned", "demonstrations")  # where the switching conditions come from


def parse_region(text: str):
    """NAME:X,Y,HALF_X,HALF_Y -> a scene-graph Region on the table surface."""
    from svip.scene_graph.settings import Region

    name, _, numbers = text.partition(":")
    try:
        x, y, hx, hy = (float(v) for v in numbers.split(","))
    except ValueError:
        raise ValueError(f"--region {text!r}: expected NAME:X,Y,HALF_X,HALF_Y") from None
    if not name:
        raise ValueError(f"--region {text!r}: the region needs a name")
    return Region(name, x, y, 0.0, hx, hy)


def _ros_agent(args: argparse.Namespace):
    """The node graph as the agent. Imported here only: the core imports no ROS, the
    svip_planner package (ROS) does."""
    import importlib

    skills = Path(args.skills)
    if args.switching == "demonstrations" and not (skills / "skill_dataset.npz").is_file():
        raise ValueError(f"no skill dataset in {skills} (make it with `svip segment`)")
    agent = importlib.import_module("svip_planner.ros_agent").RosAgent(
        switching=args.switching,
        skills=str(skills.resolve()),
        models_dir=args.models,
        noise=args.noise,
        verbose=args.verbose,
        goal=getattr(args, "goal", None),
        regions=tuple(getattr(args, "region", None) or ()),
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
    agent = BaselineAgent.load(args.agent, folder, settings, noise=args.noise)
    steps = getattr(args, "episode_steps", None)
    if steps is not None:
        if steps < 1:
            raise ValueError(f"--episode-steps must be >= 1, got {steps}")
        agent.episode_steps = agent.info["episode_steps"] = int(steps)
    return agent


def _agent(args: argparse.Namespace):
    ablations = parse_ablations(getattr(args, "ablate", None) or ())
    if ablations and (getattr(args, "agent", "svip") != "svip" or getattr(args, "ros", False)):
        raise ValueError("--ablate takes parts out of SViP run in process (not --ros, --agent)")
    if getattr(args, "agent", "svip") != "svip":
        return _baseline_agent(args)
    if getattr(args, "ros", False):
        return _ros_agent(args)
    from svip.evaluation.svip_agent import SViPAgent

    models_dir = args.models or load_yaml("train.yaml")["models_dir"]
    from svip.learning.fitting import use_configured_threads
    from svip.learning.skill_models import LearnedSkillModels

    use_configured_threads()  # the generators and the policy sample in this process

    learned = LearnedSkillModels.load(models_dir)
    policies = {"insert": learned.policy("insert")}
    if args.switching == "learned":
        models = learned
    else:
        from svip.planning.demonstration_models import DemonstrationModels

        models = DemonstrationModels.load(args.skills)
    models = ablate(models, ablations)
    agent = SViPAgent.from_models(
        models, policies, goal=getattr(args, "goal", None), noise=args.noise, verbose=args.verbose
    )
    agent.planner.regions = tuple(parse_region(r) for r in getattr(args, "region", []))
    return agent


def run(args: argparse.Namespace) -> int:
    if args.trials <= 0:
        print("svip eval: --trials must be positive")
        return 2
    try:
        agent = _agent(args)
        if getattr(args, "goal", None) and hasattr(agent, "planner"):  # checked before any trial
            from svip.cell.bridge import CellBridge
            from svip.execution.cell import InProcessCell

            bridge = CellBridge(args.setup, args.seed, on_limit="clip")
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
