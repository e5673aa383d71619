"""`svip bench eval-workers`: what fanning trials out over Ray workers buys
(svip.evaluation.workers). The same seeds run as `svip eval` runs them, each leg its own
command: serially (on PYTHONHASHSEED=0, the workers' hash seed), on the private local Ray of
`--workers 2`, and on a local Ray cluster of one-CPU nodes (each node its own raylet, as
`ray start` makes one per machine) with 1 to `nodes` workers through `--address`.

Each leg prints its wall time, its start-up (the wall time less its trials' time), trials per
minute over its trials, the speed-up against the serial leg (over the whole command and over the
trials alone), whether its records equal the serial leg's (wall and planning times left out),
and the load average before and after it: the machine may be shared, so the figures are as good
as the load is low."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from svip.files import write_json_atomic

TIMED = ("wall_time", "planning_time")  # what differs between two runs of the same trials


def _load() -> str:
    return "/".join(f"{x:.2f}" for x in os.getloadavg())


def differences(leg: dict, serial: dict) -> list[str]:
    """'seed: field a != b' for every record field (but the times) that differs."""
    out = []
    for a, b in zip(serial["records"], leg["records"], strict=True):
        out += [f"{a['seed']}: {k} {a[k]!r:.60} != {b.get(k)!r:.60}"
                for k in a if k not in TIMED and a[k] != b.get(k)]  # fmt: skip
    return out


def run_leg(name: str, eval_args: list[str], extra: list[str], env: dict, path: Path) -> dict:
    """One `svip eval` command writing `path`, timed; its summary's figures."""
    load_before = _load()
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "svip.cli", "eval", *eval_args, "--json", str(path), *extra],
        capture_output=True, text=True, env=env, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"{name}: svip eval exited {done.returncode}:\n{done.stdout[-2000:]}"
                           f"{done.stderr[-2000:]}")  # fmt: skip
    summary = json.loads(path.read_text())
    trials = summary["run"]["trials_wall_s"]
    return {
        "leg": name,
        "workers": summary["run"]["workers"],
        "wall_s": wall,
        "startup_s": wall - trials,
        "trials_wall_s": trials,
        "trials_per_min": 60.0 * summary["trials"] / trials,
        "success_rate": summary["success_rate"],
        "load_before": load_before,
        "load_after": _load(),
        "records": summary["records"],
    }


def _row(leg: dict, serial: dict | None) -> str:
    same = "-" if serial is None else ("yes" if not differences(leg, serial) else "NO")
    whole = 1.0 if serial is None else serial["wall_s"] / leg["wall_s"]
    trials = 1.0 if serial is None else serial["trials_wall_s"] / leg["trials_wall_s"]
    return (
        f"{leg['leg']:<22} {leg['workers']:>7} {leg['wall_s']:>8.1f} {leg['startup_s']:>10.1f} "
        f"{leg['trials_per_min']:>10.1f} {whole:>5.2f}x {trials:>6.2f}x {same:>9}  "
        f"{leg['load_before']} -> {leg['load_after']}"
    )


def run(
    setup: str = "id",
    trials: int = 20,
    seed: int = 470000,
    perception: str = "realistic",
    nodes: int = 4,
    json_path: str | None = None,
) -> int:
    from ray.cluster_utils import Cluster

    eval_args = ["--setup", setup, "--trials", str(trials), "--seed", str(seed),
                 "--perception", perception]  # fmt: skip
    env = {k: v for k, v in os.environ.items() if k != "PYTHONHASHSEED"}
    print(f"svip eval {' '.join(eval_args)}, each leg its own command; load average 1/5/15 min "
          f"before -> after each leg", flush=True)  # fmt: skip
    print(f"{'leg':<22} {'workers':>7} {'wall (s)':>8} {'start-up (s)':>10} {'trials/min':>10} "
          f"{'speed-up':>6} {'trials':>7} {'= serial':>9}  load", flush=True)  # fmt: skip
    legs = []
    with tempfile.TemporaryDirectory(prefix="svip-bench-workers-") as tmp:
        folder = Path(tmp)
        serial = run_leg("serial", eval_args, [], {**env, "PYTHONHASHSEED": "0"}, folder / "0.json")
        print(_row(serial, None), flush=True)
        legs.append(serial)
        local = run_leg("local Ray", eval_args, ["--workers", "2"], env, folder / "1.json")
        print(_row(local, serial), flush=True)
        legs.append(local)
        node_args = {"num_cpus": 1, "object_store_memory": 80 * 2**20}
        head = {**node_args, "include_dashboard": False}
        cluster = Cluster(initialize_head=True, head_node_args=head)
        try:
            for _ in range(nodes - 1):
                cluster.add_node(**node_args)
            cluster.wait_for_nodes()
            for k in range(1, nodes + 1):
                extra = ["--workers", str(k), "--address", cluster.address]
                path = folder / f"{len(legs)}.json"
                leg = run_leg(f"cluster {nodes}x1 CPU", eval_args, extra, env, path)
                print(_row(leg, serial), flush=True)
                legs.append(leg)
        finally:
            cluster.shutdown()
    print("speed-up: the serial leg's wall time over the leg's (the whole command; the trials "
          "alone); = serial: the records equal the serial leg's but for wall and planning "
          "times")  # fmt: skip
    for leg in legs[1:]:
        for line in differences(leg, serial):
            print(f"  {leg['leg']}, {leg['workers']} workers: seed {line}")
    if json_path:
        write_json_atomic(json_path, {"eval": eval_args, "nodes": nodes, "legs": legs,
                                      "cpus": os.cpu_count()})  # fmt: skip
        print(f"wrote {json_path}")
    return 0
