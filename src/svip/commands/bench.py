"""`svip bench NAME`: run a benchmark that prints its figures."""

from __future__ import annotations

import argparse
import importlib

BENCHMARKS = {
    "cell": "physics steps/s, render-to-cloud per frame, lock-stepped bridge real-time factor",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "Run a benchmark; it prints figures and asserts nothing. " + "; ".join(
        f"{k}: {v}" for k, v in BENCHMARKS.items()
    )
    parser.add_argument("name", choices=sorted(BENCHMARKS), help="which benchmark")


def run(args: argparse.Namespace) -> int:
    import os
    import platform

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")
    importlib.import_module(f"svip.benchmarks.{args.name}").run()
    return 0
