"""`svip train --sweep NAME=V1,V2 ...`: the sweep's runs of `svip train` as Ray tasks
(svip.learning.sweep), each into its folder under --out, and --out/sweep.json over them."""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from svip.files import write_json_atomic
from svip.learning.models_manifest import MANIFEST
from svip.learning.sweep import OPTIONS, SWEEP_FILE, SweepRun, run_sweep, sweep_runs

# the options of one run's command, in this order (--out is the run's folder)
FLAGS = (("--skill", "skill"), ("--parts", "parts"), ("--demos", "demos"),
         ("--skills", "skills"), ("--out", "out"), ("--seed", "seed"), ("--head", "head"),
         ("--max-steps", "max_steps"))  # fmt: skip


def run_args(base: argparse.Namespace, run: SweepRun) -> argparse.Namespace:
    """The options of one run: the sweep's with the run's values, --out the run's folder, and
    the `svip train` command that trains that folder alone."""
    args = argparse.Namespace(**vars(base))
    args.sweep, args.workers, args.address = [], 1, None
    swept = {}
    for name, value in run.values:
        if name in OPTIONS:
            setattr(args, OPTIONS[name], value if name == "head" else int(value))
        else:
            swept[name] = value
    # a swept --set key replaces the same key's --set
    kept = [t for t in base.set if t.partition("=")[0].strip() not in swept]
    args.set = kept + [f"{name}={value}" for name, value in swept.items()]
    args.out = str(Path(base.out) / run.folder)
    words = ["svip", "train", *(["--quick"] if args.quick else [])]
    for flag, key in FLAGS:
        if getattr(args, key, None) is not None:
            words += [flag, str(getattr(args, key))]
    for text in args.set:
        words += ["--set", text]
    args.command = shlex.join(words)
    return args


def train_run(base: argparse.Namespace, run: SweepRun) -> dict[str, Any]:
    """One run in this process (a Ray worker), its output into its folder's train.log; its
    entry of sweep.json."""
    from svip.commands.train import run as train

    args = run_args(base, run)
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    log = folder / "train.log"
    with log.open("w") as out, contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        code = train(args)
    entry: dict[str, Any] = {"exit": code, "command": args.command,
                             "seconds": round(time.perf_counter() - started, 1)}  # fmt: skip
    manifest = folder / MANIFEST
    if manifest.is_file():
        metrics = json.loads(manifest.read_text()).get("metrics", {})
        entry["final_loss"] = {part: m.get("final_loss") for part, m in sorted(metrics.items())}
    if code != 0:
        lines = log.read_text().strip().splitlines()
        entry["error"] = lines[-1] if lines else f"exit {code}"
    return entry


def run_sweep_command(args: argparse.Namespace) -> int:
    from svip.commands.train import resolve
    from svip.evaluation.workers import check_workers, ray_session
    from svip.learning.fitting import learning_config
    from svip.learning.overrides import RunOverride

    try:
        if not args.out:
            raise ValueError("--sweep needs --out: the folder of the runs' folders")
        check_workers(args.workers)
        resolve(args)
        learning = learning_config()
        for text in args.set:
            RunOverride.parse(text, learning)
        runs = sweep_runs(args.sweep, learning)
    except ValueError as exc:
        print(f"svip train: {exc}", file=sys.stderr)
        return 2
    # a worker's folder is not this one's: every path absolute
    for key in ("out", "demos", "skills"):
        setattr(args, key, str(Path(getattr(args, key)).resolve()))
    out = Path(args.out)
    print(f"svip train: a sweep of {len(runs)} runs on {args.workers} worker(s) -> {out}")
    started = time.perf_counter()
    try:
        with ray_session(args.workers, args.address):
            entries = run_sweep(runs, functools.partial(train_run, args))
    except ValueError as exc:  # the cluster cannot take the workers
        print(f"svip train: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("svip train: interrupted (the runs ended are in their folders)", file=sys.stderr)
        return 130  # as a shell reports a command that SIGINT ended
    seconds = time.perf_counter() - started
    command = shlex.join(["svip", "train", *sys.argv[2:]]) if sys.argv[1:2] == ["train"] else ""
    path = write_json_atomic(out / SWEEP_FILE, {
        "command": command, "workers": args.workers, "seconds": round(seconds, 1),
        "runs": entries,
    }, indent=2)  # fmt: skip
    failed = [e["folder"] for e in entries if e["exit"] != 0]
    print(f"{len(runs) - len(failed)} of {len(runs)} runs trained in {seconds:.0f} s -> {path}"
          + (f"; failed: {', '.join(failed)} (see their train.log)" if failed else ""))  # fmt: skip
    return 1 if failed else 0
