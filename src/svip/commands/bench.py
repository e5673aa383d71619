"""`svip bench NAME`: run a benchmark that prints its figures."""

from __future__ import annotations

import argparse
import importlib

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
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "Run a benchmark; it prints figures and asserts nothing. " + "; ".join(
        f"{k}: {v[1]}" for k, v in BENCHMARKS.items()
    )
    parser.add_argument("name", choices=sorted(BENCHMARKS), help="which benchmark")


def run(args: argparse.Namespace) -> int:
    import os
    import platform

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")
    importlib.import_module(BENCHMARKS[args.name][0]).run()
    return 0
