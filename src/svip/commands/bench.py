"""`svip bench NAME`: run a benchmark that prints its figures. `svip bench faults` runs the node
graph (svip_planner.fault_bench, imported only then: the core imports no ROS)."""

from __future__ import annotations

import argparse
import importlib

from svip.benchmarks.faults import KINDS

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
    "cloud-latency": (
        "svip_ros.cloud_latency",
        "a labelled point cloud's latency from one process to another within one network "
        "namespace and across two (as the graph across hosts), default and large socket buffers",
    ),
    "faults": (
        "svip_planner.fault_bench",
        "per node of graphs/cell.yaml SIGKILLed during execute_plan (config/faults.yaml: when), "
        "trials, succeeded (the referee agreeing), failed cleanly, hung",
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
        help="node: each node killed in turn mid-plan (world faults are not implemented yet)",
    )  # fmt: skip
    faults.add_argument("--trials", type=int, default=3, help="trials per fault (default 3)")
    faults.add_argument(
        "--seed", type=int, default=None,
        help="first trial seed (one trial a seed, the same seeds for every fault); required",
    )  # fmt: skip
    faults.add_argument("--json", default=None, help="write the figures as JSON here")
    faults.add_argument(
        "--nodes", default=None,
        help="comma-separated nodes to kill (default: every node with a fault in faults.yaml)",
    )  # fmt: skip
    faults.add_argument("--verbose", action="store_true", help="print execute_plan's feedback")
    faults.add_argument(
        "--control", action="store_true",
        help="first the same seeds with no fault (JSON: `control`), the rates to compare with",
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    import os
    import platform

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")
    if args.name != "faults":
        importlib.import_module(BENCHMARKS[args.name][0]).run()
        return 0
    problem = _faults_problem(args)
    if problem:
        print(f"svip bench faults: {problem}")
        return 2
    module = importlib.import_module(BENCHMARKS[args.name][0])
    nodes = [n.strip() for n in args.nodes.split(",") if n.strip()] if args.nodes else None
    try:
        return module.run(
            args.kind, nodes, args.trials, args.seed, args.json, args.verbose, args.control
        )
    except ValueError as exc:  # a node without a fault, a bad faults.yaml
        print(f"svip bench faults: {exc}")
        return 2


def _faults_problem(args: argparse.Namespace) -> str | None:
    if args.kind != "node":
        return f"--kind {args.kind}: only node faults are implemented yet"
    if args.seed is None or args.seed < 0:
        return "--seed: the first trial seed (>= 0) is required"
    if args.trials < 1:
        return f"--trials must be at least 1, got {args.trials}"
    return None
