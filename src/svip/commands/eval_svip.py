"""`svip eval --setup NAME`: seeded rollouts of SViP (perceive, plan, execute, replan) on the
simulated cell, with the metrics of docs/evaluation.md. The options are `svip eval`'s
(svip.commands.eval_skill.add_arguments), which hands a run without --skill to `run` here."""

from __future__ import annotations

import argparse
import contextlib
import functools
import sys
import time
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
        regions=run_regions(args),
        task=task_of(args).name if getattr(args, "task", None) else "",
        resubmits=getattr(args, "resubmits", 1),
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
    planning = task_of(args).planning_limit_s  # the task's own (tasks.yaml), else evaluation.yaml's
    if planning is not None:
        settings = dataclasses.replace(settings, planning_limit_s=planning)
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


def run_regions(args: argparse.Namespace) -> tuple[str, ...]:
    """The named regions given as text: --region's, then those the setup of a --task brings
    (setups_combined.yaml `reconfiguration`'s pad); a name given twice is --region's."""
    from svip.cell.setups import setup_regions

    given = tuple(getattr(args, "region", None) or ())
    if not getattr(args, "task", None):
        return given
    names = {r.partition(":")[0] for r in given}
    brought = setup_regions(args.setup, task_of(args).name)
    return (*given, *(r for r in brought if r.partition(":")[0] not in names))


def task_regions(args: argparse.Namespace) -> tuple:
    """The named regions of the run: run_regions' (--region's, the setup's), then the task's
    fixtures' (the bin)."""
    from svip.cell.cell_config import cell_config
    from svip.scene_graph.settings import fixture_regions

    given = tuple(parse_region(r) for r in run_regions(args))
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


def prepared_agent(args: argparse.Namespace):
    """build_agent's agent, a --goal checked against the setup's first scene before any trial."""
    agent = build_agent(args)
    if not (getattr(args, "goal", None) and hasattr(agent, "planner")):
        return agent
    from svip.cell.bridge import CellBridge
    from svip.execution.cell import InProcessCell

    bridge = CellBridge(args.setup, args.seed, on_limit="clip", task=task_of(args).name)
    try:
        agent.planner.check_goal(args.goal, InProcessCell(bridge).observe()[0])
    except ValueError:
        if hasattr(agent, "close"):
            agent.close()
        raise
    finally:
        bridge.close()
    return agent


def worker_args(args: argparse.Namespace) -> argparse.Namespace:
    """The options as a worker gets them: the paths made absolute (a worker's folder is not
    this one's)."""
    copy = argparse.Namespace(**vars(args))
    for key in ("models", "skills", "baselines"):
        if getattr(copy, key, None):
            setattr(copy, key, str(Path(getattr(copy, key)).resolve()))
    return copy


# options that change no trial's record: a run resumed with other values of these goes on
NOT_DECIDING = ("json", "md", "verbose", "workers", "address", "trials", "seed", "resources")


def _run_key(args: argparse.Namespace) -> str:
    """A hash of the options that decide the trials (the resumable files' names carry it)."""
    import hashlib
    import json

    deciding = {k: v for k, v in sorted(vars(args).items()) if k not in NOT_DECIDING}
    return hashlib.sha256(json.dumps(deciding, default=str).encode()).hexdigest()[:10]


def trial_log(args: argparse.Namespace):
    """With --json F: the run's trials as they end, beside F, so that the same command
    interrupted resumes from them; named by a hash of the options that decide the trials (a
    run with other ones starts a log of its own), removed once F is written."""
    from svip.evaluation.tables import TrialLog

    if not args.json:
        return None
    path = Path(args.json)
    return TrialLog(path.with_name(f"{path.stem}.trials-{_run_key(args)}.jsonl"))


class _Resources:
    """--resources EVERY: the graph's samples (svip.launch.resources) at the start, every
    EVERY trials and at the end, and what its shutdown left; with --json kept beside F as
    they are taken (one graph run per launch, so a resumed run's are added to the earlier)."""

    def __init__(self, args: argparse.Namespace) -> None:
        from svip.launch.resources import ResourceLog

        if not args.resources > 0:
            raise ValueError(
                f"--resources must be a positive number of trials, got {args.resources}"
            )
        if not getattr(args, "ros", False):
            raise ValueError("--resources samples the node graph's processes: give --ros too")
        self.every = args.resources
        self.monitor = None
        self.log = None
        if args.json:
            path = Path(args.json)
            self.log = ResourceLog(path.with_name(f"{path.stem}.resources-{_run_key(args)}.jsonl"))
        self.shutdown: dict | None = None

    def attach(self, agent) -> None:
        from svip.launch.resources import GraphResources

        self.monitor = GraphResources.of_supervisor(agent.session.supervisor)
        self.supervisor = agent.session.supervisor

    def sample(self, label: str, trials: int) -> None:
        if self.monitor is None:
            return
        entry = self.monitor.sample(label, trials)
        if self.log is not None:
            self.log.append("sample", entry)

    def after_shutdown(self) -> None:
        if self.monitor is None:
            return
        self.shutdown = self.monitor.after_shutdown()
        self.shutdown["shm_removed_by_launcher"] = len(self.supervisor.shm_removed)
        if self.log is not None:
            self.log.append("shutdown", self.shutdown)
        from svip.launch.resources import summary_lines

        print("\n".join(summary_lines(self.monitor.samples, self.shutdown)), flush=True)

    def section(self) -> dict:
        runs = self.log.runs() if self.log is not None else []
        if self.log is None and self.monitor is not None:
            runs = [{"samples": self.monitor.samples, "shutdown": self.shutdown}]
        return {"every": self.every, "graph_runs": runs}


def _agent_of_run(args: argparse.Namespace, stack: contextlib.ExitStack):
    """The agent in this process, or with --workers N a pool of N on Ray (closed by `stack`)."""
    from svip.evaluation.workers import ray_session, uses_ray

    if not uses_ray(args.workers, args.address):
        agent = prepared_agent(args)
    else:
        if getattr(args, "ros", False):
            raise ValueError("--workers runs SViP in process or a baseline, not --ros's graph")
        session = stack.enter_context(ray_session(args.workers, args.address))
        agent = session.pool(functools.partial(prepared_agent, worker_args(args)))
    if hasattr(agent, "close"):  # the node graph of --ros, the workers
        stack.callback(agent.close)
    return agent


def run(args: argparse.Namespace) -> int:
    from svip.evaluation.harness import TrialRecord, summarize
    from svip.evaluation.workers import check_workers

    if args.trials <= 0:
        print("svip eval: --trials must be positive")
        return 2
    seeds = list(range(args.seed, args.seed + args.trials))
    resources = None
    with contextlib.ExitStack() as stack:
        try:
            check_workers(args.workers)
            log = trial_log(args)
            done = log.records() if log else {}
            if args.resources is not None:
                resources = _Resources(args)
                # runs after the graph is closed (the stack closes in the reverse order)
                stack.callback(resources.after_shutdown)
            agent = _agent_of_run(args, stack)
        except (ValueError, FileNotFoundError) as exc:
            print(f"svip eval: {exc}")
            return 2
        except RuntimeError as exc:  # a worker's process died while it started
            print(f"svip eval: {exc}")
            return 1
        todo = [s for s in seeds if s not in done]
        if len(todo) < len(seeds):
            print(f"{log.path}: {len(seeds) - len(todo)} trials on file, {len(todo)} to run")
        ended = [len(seeds) - len(todo)]  # trials of this run on record, as they end

        def on_record(record) -> None:
            if log:
                log.append(record)
            ended[0] += 1
            if resources is not None and ended[0] % resources.every == 0:
                resources.sample(f"after {ended[0]} trials", ended[0])

        if resources is not None:
            resources.attach(agent)
            resources.sample("start", ended[0])
            # the last sample before the graph is closed, however the run ends
            stack.callback(lambda: resources.sample("end", ended[0]))
        started = time.perf_counter()
        try:
            ran = run_trials(
                agent,
                args.setup,
                todo,
                planning_limit_s=referee_settings(args).planning_limit_s,
                progress=sys.stderr.isatty(),
                on_record=on_record,
            )
        except RuntimeError as exc:  # a worker died
            print(f"svip eval: {exc}" + (f" (the trials ended are in {log.path})" if log else ""))
            return 1
        except KeyboardInterrupt:  # Ctrl-C: the stack shuts the workers down
            kept = "no --json: none kept"  # (log.path of no log raised over the interrupt)
            if log:
                kept = f"the trials ended are in {log.path}; the same command resumes from them"
            print(f"svip eval: interrupted ({kept})")
            return 130  # as a shell reports a command that SIGINT ended
        trials_wall_s = time.perf_counter() - started
        new = {r["seed"]: r for r in ran["records"]}
        records = [TrialRecord.from_dict(done[s] if s in done else new[s]) for s in seeds]
        summary = summarize(agent.name, args.setup, records)
        summary["episode_limit_s"] = referee_settings(args).episode_limit_s
        summary["perception"] = args.perception
        summary["task"] = task_of(args).name
        if getattr(agent, "info", None):  # a baseline's checkpoint and episode limit
            summary["agent_info"] = agent.info
        summary["ablate"] = list(parse_ablations(getattr(args, "ablate", None) or ()))
        # how this run went (start-up excluded): its trials' wall time, on how many workers
        summary["run"] = {"workers": args.workers, "trials_run": len(todo),
                          "trials_wall_s": trials_wall_s}  # fmt: skip
    if resources is not None:
        summary["resources"] = resources.section()
    table = markdown([summary])
    print(table, end="")
    if args.json:
        write_json(args.json, summary)
        md = args.md or str(Path(args.json).with_suffix(".md"))
        write_text_atomic(md, table)
        log.path.unlink(missing_ok=True)  # the run is whole in F
        if resources is not None and resources.log is not None:
            resources.log.path.unlink(missing_ok=True)
        print(f"wrote {args.json} and {md}")
    elif args.md:
        write_text_atomic(args.md, table)
    return 0
