"""`svip bench idle-cpu`: the CPU the default graph (config/graphs/cell.yaml) spends while
nobody asks it anything, per node, once per bridge mode.

Each graph is started as `svip launch graphs/cell.yaml` starts it, the bridge's `mode` set;
once it serves (reset_cell and execute_plan answer) and perception has published objects, it
is left alone SETTLE_S (start-up work ends: models loaded, first frames fused) and then each
node's process is sampled over the window (svip.benchmarks.idle_cpu). The client node of this
process subscribes to nothing while the window runs.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from svip.benchmarks.idle_cpu import IdleSample, report, sample_idle
from svip.launch import load_graph
from svip_planner.main_job import perceived
from svip_planner.session import GraphSession, with_parameters

ROOT = Path(__file__).resolve().parents[2]
MODES = ("realtime", "lockstep")
SETTLE_S = 10.0


def idle_sample(mode: str, seconds: float, log_root: Path, timeout: float = 180.0) -> IdleSample:
    spec = with_parameters(load_graph("graphs/cell.yaml"), {"sim_bridge": {"mode": mode}})
    log_dir = log_root / f"{mode}-{time.strftime('%Y%m%d-%H%M%S')}"
    log_dir.mkdir(parents=True, exist_ok=True)
    with (log_dir / "graph.out").open("w") as out, GraphSession(spec, log_dir, out, timeout) as g:
        g.wait_serving()
        perceived(g, timeout)
        time.sleep(SETTLE_S)
        pids = {name: g.pid(name) for name in g.supervisor.nodes}
        down = sorted(name for name, pid in pids.items() if pid is None)
        if down:
            raise RuntimeError(f"nodes {down} are not running (see {log_dir})")
        percent = sample_idle(pids, seconds, g.pid)
    return IdleSample(mode, seconds, percent)


def run(seconds: float, modes: tuple[str, ...] = MODES, json_path: str | None = None) -> int:
    log_root = ROOT / "runs" / "bench" / "idle-cpu"
    print(f"idle CPU of graphs/cell.yaml per bridge mode, {seconds:.0f} s after {SETTLE_S:.0f} s "
          f"settling (node logs under {log_root})", flush=True)  # fmt: skip
    samples = []
    for mode in modes:
        samples.append(idle_sample(mode, seconds, log_root))
        load = " ".join(f"{x:.1f}" for x in os.getloadavg())
        print(f"  {mode}: {samples[-1].total:.1f} % of a core in all (load average {load})",
              flush=True)  # fmt: skip
    report(samples, json_path)
    return 0


__all__ = ["MODES", "idle_sample", "run"]
