"""`svip tables`: the paper's Tables I and II on held-out seeds in one command (every agent on
every setup, same seeds, referee and episode limit; resumable). See svip.evaluation.tables and
config/tables.yaml."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import functools
import sys
import time

from svip.config import ConfigError
from svip.evaluation.workers import add_worker_arguments, check_workers, uses_ray


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Run every agent (SViP, Diffusion Policy, ACT) on every setup of the paper's Table I "
        "(id, xy-ood, xyh-ood; 50 trials) and Table II (unreachable, unsafe; 20 trials) on the "
        "same held-out seeds, judged by the referee with one episode limit, and write "
        "tables.md (Wilson 95% intervals beside the paper's figures), tables.json (every "
        "trial) and tables.png into --out. Interrupted, the same command resumes: trials on "
        "file are not run again (OUT/<agent>/<setup>.jsonl), with or without --workers."
    )
    parser.add_argument("--quick", action="store_true", help="a smoke run (tables.yaml quick)")
    parser.add_argument("--out", default=None, help="output folder (tables.yaml out)")
    parser.add_argument("--agents", default=None, help="comma-separated: svip,dp,act")
    parser.add_argument("--seed", type=int, default=None, help="first seed (tables.yaml seed)")
    parser.add_argument("--trials", type=int, default=None, help="trials per setup, all tables")
    parser.add_argument(
        "--episode-limit", type=float, default=None, metavar="SECONDS",
        help="simulated seconds per trial, every agent (evaluation.yaml's)",
    )  # fmt: skip
    add_worker_arguments(parser, "every agent's trials")


def build_agent(name: str, episode_limit: float | None):
    """The agent `name` as `svip eval --agent NAME` builds it (its defaults)."""
    from svip.commands import eval_skill, eval_svip

    parser = argparse.ArgumentParser()
    eval_skill.add_arguments(parser)
    args = parser.parse_args(["--agent", name])
    args.episode_limit = episode_limit
    return eval_svip.build_agent(args)


def _agent_factory(episode_limit: float | None, session=None):
    """Agents built once per agent name: in this process, or as a pool of a Ray session's
    workers (svip.evaluation.workers), each worker building its own."""

    def make(name: str):
        if session is None:
            return build_agent(name, episode_limit)
        return session.pool(functools.partial(build_agent, name, episode_limit))

    return make


def run(args: argparse.Namespace) -> int:
    from svip.evaluation.tables import AGENT_NAMES, TablesSettings, run_tables, write_tables

    try:
        settings = TablesSettings.load()
        agents = tuple(a for a in (args.agents or "").split(",") if a) or None
        for name in agents or ():
            if name not in AGENT_NAMES:
                raise ValueError(f"--agents: unknown agent {name!r} ({', '.join(AGENT_NAMES)})")
        if args.seed is not None:
            if args.seed < 0:
                raise ValueError(f"--seed must be >= 0, got {args.seed}")
            settings = dataclasses.replace(settings, seed=args.seed)
        if args.trials is not None:
            if args.trials < 1:
                raise ValueError(f"--trials must be >= 1, got {args.trials}")
            settings = dataclasses.replace(
                settings,
                tables=tuple(dataclasses.replace(t, trials=args.trials) for t in settings.tables),
                quick=dataclasses.replace(settings.quick, trials=args.trials),
            )
        if args.episode_limit is not None and not args.episode_limit > 0:
            raise ValueError(f"--episode-limit must be > 0, got {args.episode_limit}")
        check_workers(args.workers)
    except (ValueError, ConfigError) as exc:
        print(f"svip tables: {exc}", file=sys.stderr)
        return 2
    out = args.out or settings.out
    started = time.perf_counter()
    try:
        with contextlib.ExitStack() as stack:
            session = None
            if uses_ray(args.workers, args.address):
                from svip.evaluation.workers import ray_session

                session = stack.enter_context(ray_session(args.workers, args.address))
            summaries = run_tables(
                settings,
                _agent_factory(args.episode_limit, session),
                out,
                quick=args.quick,
                agents=agents,
                progress=sys.stderr.isatty(),
            )
    except (ValueError, FileNotFoundError) as exc:
        print(f"svip tables: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # a worker died; the trials ended are on file
        print(f"svip tables: {exc} (run it again to resume)", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # Ctrl-C: the trials ended are on file, Ray is shut down
        print("svip tables: interrupted (run it again to resume)", file=sys.stderr)
        return 130  # as a shell reports a command that SIGINT ended
    written = write_tables(summaries, settings, out)
    print(written["text"], end="")
    print(
        f"wrote {written['markdown']}, {written['json']} and {written['chart']} "
        f"({time.perf_counter() - started:.0f} s)"
    )
    return 0
