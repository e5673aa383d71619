"""`svip demos`: record a task's scripted demonstrations as rosbag2 (mcap) episodes plus an
index."""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from tqdm import tqdm

from svip.bags import index_entry, read_index, write_index
from svip.bags.index import DatasetIndexError, entries_of_bags, index_path
from svip.cell.setups import setup_names
from svip.cell.tasks import task_registry

_RECORDER = None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    tasks = task_registry()
    parser.description = (
        "Run a task's scripted demonstration (config/tasks.yaml: the bimanual insertion by "
        "default, or the handoff) on seeded setups of the task and record each successful "
        "episode as the robot would (joint states, commands, top-camera depth and labels, "
        "perceived object and gripper centres, segmented clouds, /clock) into DIR/episode_SSSS "
        "(a rosbag2 folder, mcap storage), with DIR/index.json listing them. A seed whose "
        "script fails is reported and not recorded; the script's success rate over the seeds "
        "tried is printed. Bags already in DIR are kept and not recorded again."
    )
    parser.add_argument(
        "--task",
        default=tasks.default.name,
        choices=tasks.names,
        help=f"the task (default: {tasks.default.name})",
    )
    parser.add_argument(
        "--n",
        "--episodes",
        dest="n",
        type=int,
        default=50,
        help="successful episodes wanted (50)",
    )
    parser.add_argument(
        "--out",
        default=None,
        help="output folder (default: the task's, tasks.yaml demo.out: "
        + ", ".join(f"{t.demo.out} for {t.name}" for t in tasks.values() if t.demo)
        + ")",
    )
    parser.add_argument(
        "--setup",
        default="id",
        help="a setup of the task (id); "
        + "; ".join(f"{t}: {', '.join(setup_names(t))}" for t in tasks),
    )
    parser.add_argument("--seed", type=int, default=0, help="first seed (0); seeds count up")
    parser.add_argument(
        "--max-attempts", type=int, default=None, help="give up after this many seeds (2 n)"
    )
    parser.add_argument("--noise", action="store_true", help="apply the depth noise model")
    parser.add_argument(
        "--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes"
    )


def _init_worker(noise: bool, task: str) -> None:
    global _RECORDER
    from svip.demos.record import DemoRecorder

    _RECORDER = DemoRecorder(noise=noise, task=task)


def _record(task: tuple[str, int, str]):
    setup, seed, path = task
    return _RECORDER.record(setup, seed, Path(path))


def _existing(out: Path) -> dict[int, object]:
    """The episodes already in `out`: its index's, or where the index is missing or cannot be
    read, those of the bags there (the index is rewritten from them; a bag is never recorded
    over)."""
    try:
        return {e.seed: e for e in read_index(out)}
    except DatasetIndexError as exc:
        entries, problems = entries_of_bags(out)
        if entries or index_path(out).is_file():
            print(f"svip demos: {exc.reason}; indexing the {len(entries)} bags in {out} anew")
        for problem in problems:
            print(f"svip demos: skipped {problem}")
        if entries:
            write_index(out, sorted(entries, key=lambda e: e.seed))
        return {e.seed: e for e in entries}


def run(args: argparse.Namespace) -> int:
    if args.n <= 0:
        print("svip demos: --n must be positive")
        return 2
    task = task_registry()[args.task]
    if task.demo is None:
        print(f"svip demos: task {task.name} has no scripted demonstration (tasks.yaml)")
        return 2
    if args.setup not in setup_names(task.name):
        known = ", ".join(setup_names(task.name))
        print(f"svip demos: task {task.name} has no setup {args.setup!r} (its setups: {known})")
        return 2
    out = Path(args.out if args.out is not None else task.demo.out)
    out.mkdir(parents=True, exist_ok=True)
    entries = {seed: e for seed, e in _existing(out).items() if e.success}
    max_attempts = args.max_attempts or 2 * args.n
    seeds = [
        s
        for s in range(args.seed, args.seed + max_attempts)
        if s not in entries and not (out / f"episode_{s:04d}").exists()
    ]
    wanted = args.n - len(entries)
    print(
        f"svip demos: task {task.name}, setup {args.setup}: {len(entries)} episodes already "
        f"in {out}, recording {max(wanted, 0)} more"
    )
    attempts = failures = 0
    started = time.perf_counter()
    bar = tqdm(total=max(wanted, 0), unit="episode", disable=not sys.stderr.isatty())
    init = (args.noise, task.name)
    with ProcessPoolExecutor(args.jobs, initializer=_init_worker, initargs=init) as pool:
        while wanted > 0 and seeds:
            batch, seeds = seeds[: args.jobs], seeds[args.jobs :]
            tasks = [(args.setup, s, str(out / f"episode_{s:04d}")) for s in batch]
            for result in pool.map(_record, tasks):
                attempts += 1
                if result.success and wanted > 0:
                    entries[result.seed] = index_entry(result.path)
                    write_index(out, sorted(entries.values(), key=lambda e: e.seed))
                    wanted -= 1
                    bar.update(1)
                elif not result.success:
                    failures += 1
                    why = result.failure or f"the {task.name} did not succeed"
                    print(f"seed {result.seed}: failed ({why})")
                if not bar.disable:
                    continue
                print(
                    f"seed {result.seed}: {'ok' if result.success else 'dropped'} "
                    f"({result.seconds:.1f} s)",
                    flush=True,
                )
    bar.close()
    elapsed = time.perf_counter() - started
    rate = 100.0 * (attempts - failures) / attempts if attempts else 100.0
    size = sum(e.size_bytes for e in entries.values()) / 1e6
    print(
        f"scripted success: {attempts - failures}/{attempts} ({rate:.0f}%) in {elapsed:.0f} s; "
        f"{len(entries)} episodes, {size:.1f} MB in {out}"
    )
    if len(entries) < args.n:
        print(f"svip demos: only {len(entries)} of {args.n} episodes after {max_attempts} seeds")
        return 1
    return 0
