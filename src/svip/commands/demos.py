"""`svip demos`: record scripted demonstrations as rosbag2 (mcap) episodes plus an index."""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from tqdm import tqdm

from svip.bags import index_entry, read_index, write_index
from svip.bags.index import DatasetIndexError
from svip.cell.setups import SETUP_NAMES

_RECORDER = None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Run the scripted bimanual insertion on seeded setups and record each successful "
        "episode as the robot would (joint states, commands, top-camera depth and labels, "
        "perceived object and gripper centres, segmented clouds, /clock) into DIR/episode_SSSS "
        "(a rosbag2 folder, mcap storage), with DIR/index.json listing them. Failed episodes "
        "are dropped and counted. Bags already in DIR are kept and not recorded again."
    )
    parser.add_argument("--n", type=int, default=50, help="successful episodes wanted (50)")
    parser.add_argument("--out", default="data/demos", help="output folder (data/demos)")
    parser.add_argument("--setup", default="id", choices=SETUP_NAMES, help="setup (id)")
    parser.add_argument("--seed", type=int, default=0, help="first seed (0); seeds count up")
    parser.add_argument(
        "--max-attempts", type=int, default=None, help="give up after this many seeds (2 n)"
    )
    parser.add_argument("--noise", action="store_true", help="apply the depth noise model")
    parser.add_argument(
        "--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes"
    )


def _init_worker(noise: bool) -> None:
    global _RECORDER
    from svip.demos.record import DemoRecorder

    _RECORDER = DemoRecorder(noise=noise)


def _record(task: tuple[str, int, str]):
    setup, seed, path = task
    return _RECORDER.record(setup, seed, Path(path))


def _existing(out: Path) -> dict[int, object]:
    try:
        return {e.seed: e for e in read_index(out)}
    except DatasetIndexError:
        return {}


def run(args: argparse.Namespace) -> int:
    if args.n <= 0:
        print("svip demos: --n must be positive")
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    entries = {seed: e for seed, e in _existing(out).items() if e.success}
    max_attempts = args.max_attempts or 2 * args.n
    seeds = [s for s in range(args.seed, args.seed + max_attempts) if s not in entries]
    wanted = args.n - len(entries)
    print(f"svip demos: {len(entries)} episodes already in {out}, recording {max(wanted, 0)} more")
    attempts = failures = 0
    started = time.perf_counter()
    bar = tqdm(total=max(wanted, 0), unit="episode", disable=not sys.stderr.isatty())
    with ProcessPoolExecutor(args.jobs, initializer=_init_worker, initargs=(args.noise,)) as pool:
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
                    print(f"seed {result.seed}: failed ({result.failure or 'no insertion'})")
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
