"""`svip launch GRAPH.yaml`: start a node graph, each node its own process."""

from __future__ import annotations

import argparse
import os
import signal
import time
from pathlib import Path

from svip.launch import LaunchError, Supervisor, domains, load_graph


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Start every node of GRAPH (a YAML graph file, e.g. graphs/cell.yaml under config/) as "
        "its own OS process with its parameters, print each log line prefixed with the node's "
        "name, and stop all of them cleanly on Ctrl-C or SIGTERM. A node that dies is reported "
        "and, by its on_exit policy, restarted or the graph is stopped."
    )
    parser.add_argument("graph", help="graph file (path, or relative to config/)")
    parser.add_argument(
        "--log-dir",
        default=None,
        help="folder for node logs and ROS logs (default: log/launch/<graph>-<time>)",
    )
    parser.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="ROS_DOMAIN_ID for all nodes (default: $ROS_DOMAIN_ID; see --random-domain); "
        "one another graph on this host uses is taken as given, with a warning",
    )
    parser.add_argument(
        "--random-domain",
        action="store_true",
        help="pick a ROS domain in 1..101 that no DDS participant on this host uses and no "
        "other picker holds; held until the graph stops",
    )
    parser.add_argument(
        "--duration", type=float, default=None, help="stop the graph after this many seconds"
    )
    parser.add_argument(
        "--host",
        default=None,
        help="comma-separated hosts of the graph's `hosts` section whose nodes to start here "
        "(default: every node of a graph without hosts, else those of its network namespaces)",
    )


def run(args: argparse.Namespace) -> int:
    hosts = [h.strip() for h in args.host.split(",") if h.strip()] if args.host else None
    try:
        spec = load_graph(args.graph).on_hosts(hosts)
    except LaunchError as exc:
        print(f"svip launch: {exc}")
        return 2
    root = Path(__file__).resolve().parents[3]
    stamp = time.strftime("%Y%m%d-%H%M%S")
    log_dir = (
        Path(args.log_dir) if args.log_dir else root / "log" / "launch" / f"{spec.name}-{stamp}"
    )
    env = dict(os.environ)
    warning = None
    if args.domain_id is not None:
        if not 0 <= args.domain_id <= domains.MAX_DOMAIN:
            print(f"svip launch: --domain-id must be in 0..232, got {args.domain_id}")
            return 2
        env["ROS_DOMAIN_ID"] = str(args.domain_id)
    if args.random_domain and args.domain_id is None:
        try:
            env["ROS_DOMAIN_ID"] = str(domains.hold_free_domain())
        except domains.DomainError as exc:
            print(f"svip launch: {exc}")
            return 2
    else:  # as given (ROS's default 0 when unset): say so when another graph uses it
        given = env.get("ROS_DOMAIN_ID", "").strip() or "0"
        if given.isdigit():
            warning = domains.hold_given_domain(int(given), "--random-domain picks a free one")
    supervisor = Supervisor(spec, log_dir, env=env)
    if "ROS_DOMAIN_ID" in env:
        supervisor.say(f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}")
    if warning:
        supervisor.say(warning)
    signal.signal(signal.SIGINT, supervisor.request_stop)
    signal.signal(signal.SIGTERM, supervisor.request_stop)
    return supervisor.run(duration_s=args.duration)
