"""`svip bench NAME`: run a benchmark that prints its figures. `svip bench faults` runs the node
graph (svip_planner.fault_bench, imported only then: the core imports no ROS) for node faults,
SViP in process (svip.benchmarks.world_faults) for world faults."""

from __future__ import annotations

import argparse
import importlib

from svip.benchmarks.faults import KINDS
from svip.perception.profiles import PROFILE_NAMES

# name -> (module with run(), what it prints)
BENCHMARKS = {
    "cell": (
        "svip.benchmarks.cell",
        "physics steps/s, render-to-cloud per frame, lock-stepped bridge real-time factor",
    ),
    "learning": (
        "svip.learning.benchmark",
        "generator latency for 16 samples (q, tau, joint), validator queries/s (against FCL), "
        "policy time per action chunk, on CPU, each with its baseline",
    ),
    "plan-services": (
        "svip_planner.plan_benchmark",
        "plan_task's planning time on the lock-stepped cell graph with the learned models in "
        "the planner's process and through the learned services, and the ratio",
    ),
    "plan-graph": (
        "svip_planner.plan_graph_bench",
        "plan_task's planning time on graphs/cell.yaml (the bridge real-time, then lock-stepped) "
        "against the same planner and scenes in one process, and the ratios",
    ),
    "cloud-latency": (
        "svip_ros.cloud_latency",
        "a labelled point cloud's latency from one process to another within one network "
        "namespace and across two (as the graph across hosts), default and large socket buffers",
    ),
    "eval-workers": (
        "svip.benchmarks.eval_workers",
        "svip eval's trials serially, on a local Ray with 2 workers and on a local Ray cluster "
        "of one-CPU nodes with 1..N workers (--address): wall time, start-up, trials/min, "
        "speed-up, records equal to the serial run's, load average",
    ),
    "clearance-planning": (
        "svip.benchmarks.clearance_planning",
        "Table-to-Bin's planning time against 3..8 cubes: each placement planned alone (the "
        "executive's agenda) and the whole goal at once (--seed, --trials scenes per count, "
        "--json F also writes F's PNG plot)",
    ),
    "idle-cpu": (
        "svip_planner.idle_cpu_bench",
        "the idle default graph's CPU per node and in all, % of one core, the bridge real-time "
        "and lock-stepped (--seconds of sampling, 30; --json)",
    ),
    "operator-session": (
        "svip_planner.operator_session",
        "an operator's session on the lock-stepped cell graph through its services: "
        "reset_cell (--setup, the next seed from --seed), plan_task, execute_plan with the "
        "plan, in a loop for --minutes; per cycle the outcome, call times and the referee's "
        "verdict; each node's RSS and threads at the start, every --resources-every cycles and "
        "at the end; after shutdown the processes and shared-memory files left",
    ),
    "faults": (
        "svip_planner.fault_bench",
        "per node of graphs/cell.yaml SIGKILLed during execute_plan, and per world fault "
        "injected by the simulated cell (--kind; config/faults.yaml: when), trials, succeeded "
        "(the referee agreeing), failed cleanly, hung",
    ),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "Run a benchmark; it prints figures and asserts nothing. " + "; ".join(
        f"{k}: {v[1]}" for k, v in BENCHMARKS.items()
    )
    parser.add_argument("name", choices=sorted(BENCHMARKS), help="which benchmark")
    faults = parser.add_argument_group("faults")
    faults.add_argument(
        "--kind", choices=KINDS, default="node",
        help="node: each node killed in turn mid-plan (the graph); world: each world fault in "
        "turn (in process); all: both, one report",
    )  # fmt: skip
    faults.add_argument(
        "--trials", type=int, default=None,
        help="trials per fault (default 3); eval-workers: trials per leg (default 20)",
    )  # fmt: skip
    faults.add_argument(
        "--seed", type=int, default=None,
        help="first trial seed (one trial a seed, the same seeds for every fault or leg); "
        "required",
    )  # fmt: skip
    faults.add_argument("--json", default=None, help="write the figures as JSON here")
    faults.add_argument(
        "--nodes", default=None,
        help="comma-separated nodes to kill (default: every node with a fault in faults.yaml)",
    )  # fmt: skip
    faults.add_argument(
        "--world-faults", default=None, metavar="NAMES",
        help="comma-separated world faults (default: every one in faults.yaml's world:)",
    )  # fmt: skip
    workers = parser.add_argument_group("eval-workers (also --trials, --seed, --json)")
    workers.add_argument("--setup", default="id", help="the setup of every leg (id)")
    workers.add_argument(
        "--perception", choices=PROFILE_NAMES, default="realistic",
        help="the perception profile of every leg (realistic)",
    )  # fmt: skip
    workers.add_argument(
        "--cluster-nodes", type=int, default=4, metavar="N",
        help="one-CPU nodes of the local cluster; its legs run 1..N workers (4)",
    )  # fmt: skip
    session = parser.add_argument_group(
        "operator-session (also --seed, required, --setup, --perception, --json, --verbose)"
    )
    session.add_argument(
        "--minutes", type=float, default=30.0,
        help="no new cycle starts after this many minutes (30); the one under way finishes",
    )  # fmt: skip
    session.add_argument("--cycles", type=int, default=None, help="at most this many cycles")
    session.add_argument(
        "--task", default=None, help="the cell task of tasks.yaml (default: the insertion)"
    )
    session.add_argument(
        "--resources-every", type=int, default=5, metavar="N",
        help="a resource sample every N cycles (5), besides the start and the end",
    )  # fmt: skip
    idle = parser.add_argument_group("idle-cpu (also --json)")
    idle.add_argument(
        "--seconds", type=float, default=30.0, help="the sampling window per bridge mode (30)"
    )
    faults.add_argument("--verbose", action="store_true", help="print execute_plan's feedback")
    faults.add_argument(
        "--control", action="store_true",
        help="first the same seeds with no fault (JSON: `control`), the rates to compare with",
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    import os
    import platform

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")
    if args.name == "clearance-planning":
        return _clearance_planning(args)
    if args.name == "eval-workers":
        return _eval_workers(args)
    if args.name == "operator-session":
        return _operator_session(args)
    if args.name == "idle-cpu":
        if args.seconds <= 0:
            print("svip bench idle-cpu: --seconds must be > 0")
            return 2
        return importlib.import_module(BENCHMARKS[args.name][0]).run(
            args.seconds, json_path=args.json
        )
    if args.trials is None:
        args.trials = 3
    if args.name != "faults":
        importlib.import_module(BENCHMARKS[args.name][0]).run()
        return 0
    problem = _faults_problem(args)
    if problem:
        print(f"svip bench faults: {problem}")
        return 2
    nodes = [n.strip() for n in args.nodes.split(",") if n.strip()] if args.nodes else None
    world = _names(args.world_faults)
    try:
        if args.kind == "world":
            from svip.benchmarks.world_faults import main

            return main(args.trials, args.seed, args.json, world, args.verbose)
        module = importlib.import_module(BENCHMARKS[args.name][0])
        return module.run(
            args.kind, nodes, args.trials, args.seed, args.json, args.verbose, args.control, world
        )
    except ValueError as exc:  # a node or world fault not in faults.yaml, a bad faults.yaml
        print(f"svip bench faults: {exc}")
        return 2


def _eval_workers(args: argparse.Namespace) -> int:
    from svip.benchmarks.eval_workers import run

    trials = 20 if args.trials is None else args.trials
    if args.seed is None or args.seed < 0 or trials < 1 or args.cluster_nodes < 1:
        print("svip bench eval-workers: --seed (a fresh block, >= 0) is required; --trials and "
              "--cluster-nodes must be >= 1")  # fmt: skip
        return 2
    return run(args.setup, trials, args.seed, args.perception, args.cluster_nodes, args.json)


def _operator_session(args: argparse.Namespace) -> int:
    from svip.cell.setups import check_setup_name

    name = "svip bench operator-session"
    if args.seed is None or args.seed < 0:
        print(f"{name}: --seed (the first seed of a fresh block, >= 0) is required")
        return 2
    if not args.minutes > 0 or (args.cycles is not None and args.cycles < 1):
        print(f"{name}: --minutes must be > 0 and --cycles >= 1")
        return 2
    if args.resources_every < 1:
        print(f"{name}: --resources-every must be >= 1 cycles, got {args.resources_every}")
        return 2
    try:
        check_setup_name(args.setup, args.task)
    except ValueError as exc:
        print(f"{name}: {exc}")
        return 2
    # the agent of `svip eval --ros` (its graph and goal), SViP's defaults otherwise
    defaults = dict(ros=True, agent="svip", ablate=[], switching="learned", skills=None,
                    models=None, goal=None, region=None)  # fmt: skip
    for key, value in defaults.items():
        setattr(args, key, value)
    module = importlib.import_module(BENCHMARKS[args.name][0])
    try:
        return module.run(args)
    except ValueError as exc:  # the graph did not start
        print(f"{name}: {exc}")
        return 2


def _clearance_planning(args: argparse.Namespace) -> int:
    from svip.benchmarks.clearance_planning import run

    scenes = 2 if args.trials is None else args.trials
    if args.seed is None or args.seed < 0 or scenes < 1:
        print("svip bench clearance-planning: --seed (>= 0) is required; --trials (scenes per "
              "count) must be >= 1")  # fmt: skip
        return 2
    perception = getattr(args, "perception", "realistic")
    return run(args.seed, scenes, args.json, perception, whole_limit_s=30.0)


def _names(text: str | None) -> list[str] | None:
    return [n.strip() for n in text.split(",") if n.strip()] if text else None


def _faults_problem(args: argparse.Namespace) -> str | None:
    if args.kind == "world" and (args.control or args.nodes):
        return "--control and --nodes are the node faults' (--kind node or all)"
    if args.seed is None or args.seed < 0:
        return "--seed: the first trial seed (>= 0) is required"
    if args.trials < 1:
        return f"--trials must be at least 1, got {args.trials}"
    return None
