"""`svip bench plan-graph`: plan_task's planning time on the default graph against the same
planner in one process, with no ROS.

In process: a child interpreter (HASH_SEED, as the graph's nodes get it: the search visits sets
of names in hash order; one thread per pool and one torch thread, as the planner node runs)
builds the planner as the planner node does (switching learned, the models in its process),
perceives each scene of plan_benchmark.SCENES through an in-process cell
(svip.execution.cell.InProcessCell: the same perception, on float depth rather than the
bridge's millimetres) and plans it with the scene's seed REPEATS times, after one warm-up
plan. On the graph: config/graphs/cell.yaml as `svip launch` starts it (the bridge in real
time), then with the bridge lock-stepped, plan_task on the same scenes and seeds
(plan_benchmark.plan_scenes). Printed: each plan, the medians per leg, and each graph leg's
ratio to the in-process one, of the planner's own time and of plan_task's round trip.
"""

from __future__ import annotations

import contextlib
import json
import os
import statistics
import subprocess
import sys
import time

from svip_planner.plan_benchmark import HASH_SEED, REPEATS, ROOT, SCENES, plan_scenes

BRIDGE_MODES = ("realtime", "lockstep")


def in_process() -> list[dict]:
    """Each SCENES plan's time in this process (run in the child)."""
    import torch

    from svip.cell.bridge import CellBridge
    from svip.execution.cell import InProcessCell
    from svip.planning.assembly import PlannerSources, build_planner

    torch.set_num_threads(1)  # as the planner node (config/nodes/planner.yaml threads)
    planner = build_planner(PlannerSources(switching="learned"))
    out = []
    for k, (setup, seed) in enumerate((SCENES[0], *SCENES)):
        with contextlib.closing(CellBridge(setup, seed, on_limit="clip")) as bridge:
            scene = InProcessCell(bridge).observe()[0]
        for _ in range(1 if k == 0 else REPEATS):
            start = time.perf_counter()
            result = planner.plan(scene, None, None, seed=seed)
            wall = time.perf_counter() - start
            if not result.solved:
                raise RuntimeError(f"in process: no plan for {setup} {seed}: {result.reason}")
            if k:  # not the warm-up plan
                skeleton = result.plan.skeleton()
                timing = {"planning_s": result.planning_time, "wall_s": wall}
                out.append({"scene": [setup, seed], **timing, "steps": len(skeleton)})
    return out


def _in_process_leg() -> list[dict]:
    # the hash seed and the one thread per pool the graph's nodes get (svip.launch)
    env = {"OMP_NUM_THREADS": "1", **os.environ, "PYTHONHASHSEED": HASH_SEED}
    code = "import json, svip_planner.plan_graph_bench as b; print(json.dumps(b.in_process()))"
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True
    )
    if done.returncode != 0:
        raise RuntimeError(f"the in-process leg failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def run() -> None:
    log_root = ROOT / "runs" / "bench" / "plan-graph"
    print(f"plan_task's planning, {len(SCENES)} scenes x {REPEATS}, in process and on "
          f"graphs/cell.yaml (node logs under {log_root})", flush=True)  # fmt: skip
    local = _in_process_leg()
    for t in local:
        setup, seed = t["scene"]
        print(f"  in process {setup:8s} seed {seed}: planning {t['planning_s']:.3f} s, "
              f"{t['steps']} steps", flush=True)  # fmt: skip
    base = statistics.median(t["planning_s"] for t in local)
    rows = [("in process", base, statistics.median(t["wall_s"] for t in local))]
    for bridge_mode in BRIDGE_MODES:
        timings = plan_scenes("in_process", log_root, bridge_mode=bridge_mode)
        rows.append(
            (
                f"graph, bridge {bridge_mode}",
                statistics.median(t.planning_s for t in timings),
                statistics.median(t.round_trip_s for t in timings),
            )
        )
    for name, planning, round_trip in rows:
        ratios = f"{planning / base:.2f}x, {round_trip / base:.2f}x the in-process planning"
        print(f"{name:24s}: median planning {planning:.3f} s, round trip {round_trip:.3f} s "
              f"({ratios})")  # fmt: skip


if __name__ == "__main__":
    run()
