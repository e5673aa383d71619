"""`svip bench plan-services`: the planning time of plan_task with the learned models in the
planner node's process and through the graph's learned services.

config/graphs/cell.yaml is started twice, its bridge lock-stepped (as the main job runs it) and
the planner's switching learned, once per `learned_models` (in_process, service); each time
the cell is reset to each setup and seed of SCENES and plan_task plans its default goal with
that seed REPEATS times, after one warm-up plan (the first inference of a process is slow,
and the service clients' first request waits for the services to be matched). Printed per plan:
the planner's own planning time and plan_task's round trip; then the medians per mode and their
ratio (service / in process). The same seed must give the same skeleton both ways; a difference
is printed. Both graphs run with one PYTHONHASHSEED (HASH_SEED): the search visits sets of
names in their hash order, so two planner processes with different hash seeds may find
different plans for the same seed and scene, whichever way their models are served.
"""

from __future__ import annotations

import os
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

from svip.launch import load_graph
from svip_msgs.srv import PlanTask
from svip_planner.main_job import perceived
from svip_planner.service_models import ServiceClient
from svip_planner.session import GraphSession, step_label, with_parameters

ROOT = Path(__file__).resolve().parents[2]
MODES = ("in_process", "service")
# setups and seeds planned: no obstacle (7 steps), and the pole in the skill's way (the
# validator is asked, the pole moved: 11 steps)
SCENES = (("xyh-ood", 3), ("xyh-ood", 4), ("unsafe", 0), ("unsafe", 1))
REPEATS = 3  # plans of each scene (the cell as reset, the same seed)
HASH_SEED = "0"  # PYTHONHASHSEED of both graphs' nodes


@dataclass(frozen=True)
class Timing:
    scene: tuple[str, int]
    planning_s: float  # the planner's own time (Plan.planning_time)
    round_trip_s: float  # plan_task, request to reply, seen by the client
    skeleton: tuple[str, ...]


def plan_scenes(
    mode: str, log_root: Path, timeout: float = 180.0, bridge_mode: str = "lockstep"
) -> list[Timing]:
    """plan_task on each of SCENES in a graph whose planner has `learned_models` `mode`, its
    bridge stepping `bridge_mode`."""
    overrides = {
        "sim_bridge": {"mode": bridge_mode, "on_limit": "clip"},
        "planner": {"switching": "learned", "learned_models": mode},
    }
    spec = with_parameters(load_graph("graphs/cell.yaml"), overrides)
    os.environ["PYTHONHASHSEED"] = HASH_SEED  # the nodes' (the launcher passes it on)
    log_dir = log_root / f"{mode}-{bridge_mode}-{time.strftime('%Y%m%d-%H%M%S')}"
    log_dir.mkdir(parents=True, exist_ok=True)
    timings = []
    with (log_dir / "graph.out").open("w") as out, GraphSession(spec, log_dir, out, timeout) as g:
        g.wait_ready()
        # one client, matched before its first plan (a probe answered at once: a timeout out of
        # range), kept for all: a fresh client's first reply can be dropped by Fast DDS
        probe = PlanTask.Request(timeout=-1.0)
        plan_task = ServiceClient(g.node, PlanTask, "plan_task", probe, timeout)
        for k, (setup, seed) in enumerate((SCENES[0], *SCENES)):
            reply = g.reset(setup, seed)
            if not reply.success:
                raise RuntimeError(f"reset_cell {setup} {seed}: {reply.message}")
            perceived(g, timeout)
            for _ in range(1 if k == 0 else REPEATS):
                start = time.perf_counter()
                try:
                    planned = plan_task.call(PlanTask.Request(seed=seed))
                except ValueError as exc:  # answered: no plan
                    raise RuntimeError(f"plan_task on {setup} {seed} ({mode}): {exc}") from None
                round_trip = time.perf_counter() - start
                if k == 0:
                    continue  # the warm-up plan
                skeleton = tuple(step_label(s) for s in planned.plan.steps)
                timing = Timing((setup, seed), planned.plan.planning_time, round_trip, skeleton)
                timings.append(timing)
                print(
                    f"  {mode:10s} {setup:8s} seed {seed}: planning {timing.planning_s:.3f} s, "
                    f"plan_task {round_trip:.3f} s, {len(skeleton)} steps",
                    flush=True,
                )
    return timings


def run() -> None:
    log_root = ROOT / "runs" / "bench" / "plan-services"
    print(f"plan_task on the lock-stepped cell graph, {len(SCENES)} scenes, per learned_models "
          f"(node logs under {log_root})")  # fmt: skip
    results = {mode: plan_scenes(mode, log_root) for mode in MODES}
    medians = {}
    for mode, timings in results.items():
        planning = statistics.median(t.planning_s for t in timings)
        round_trip = statistics.median(t.round_trip_s for t in timings)
        medians[mode] = (planning, round_trip)
        print(f"{mode:10s}: median planning {planning:.3f} s, plan_task {round_trip:.3f} s")
    (p_in, r_in), (p_sv, r_sv) = medians["in_process"], medians["service"]
    print(f"service / in_process: planning {p_sv / p_in:.2f}x, plan_task {r_sv / r_in:.2f}x")
    for a, b in zip(results["in_process"], results["service"], strict=True):
        if a.skeleton != b.skeleton:
            print(f"DIFFERENT PLANS on {a.scene}: {' '.join(a.skeleton)} / {' '.join(b.skeleton)}")


__all__ = ["MODES", "SCENES", "plan_scenes", "run"]
