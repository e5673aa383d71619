"""The main job: bring the whole node graph up on the simulated cell, plan and execute an
insertion on a seeded XYH-OOD setup, report, save a picture of the final scene, shut down.

Steps: start config/graphs/cell.yaml through the launcher (bridge, perception, scene graph
monitor, policy runner, planner); reset the cell to the setup; print what perception sees;
ask the planner node for a plan (plan_task) and print its skeleton; run it (execute_plan,
with the executive's per-step feedback and replanning); print the outcome as the robot saw it,
then the referee's verdict (the simulator's truth, read for this report only); save a picture
of the final scene under runs/main/; stop every node.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from svip.evaluation.referee import verdict_line
from svip.launch import load_graph
from svip_msgs.msg import DetectedObjects
from svip_planner.session import GraphSession, step_label, with_parameters
from svip_ros.qos import RELIABLE

ROOT = Path(__file__).resolve().parents[2]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="svip main",
        description="Bring the SViP node graph up on the simulated ALOHA cell, plan and execute "
        "a goal (default: the insertion) on a seeded setup, print the plan skeleton and the "
        "outcome, save a picture of the final scene and shut down.",
    )
    parser.add_argument("--graph", default="graphs/cell.yaml", help="graph file under config/")
    parser.add_argument(
        "--host",
        default=None,
        help="comma-separated hosts of a graph with hosts whose nodes this job starts (the "
        "others started on their machines by `svip launch GRAPH --host NAME`); default: every "
        "node of a graph without hosts, else those of its network namespaces",
    )
    parser.add_argument("--setup", default="xyh-ood", help="setup to reset to (default xyh-ood)")
    parser.add_argument("--seed", type=int, default=3, help="seed of the setup (default 3)")
    parser.add_argument("--goal", default="(DoneBiOp insert)", help="goal formula")
    parser.add_argument(
        "--switching",
        choices=("demonstrations", "learned"),
        default=None,
        help="switching conditions of the planner (default: the planner node's YAML)",
    )
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                        help="how the bridge steps the cell (default lockstep)")  # fmt: skip
    parser.add_argument("--out", default="runs/main", help="output folder (default runs/main)")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for nodes")
    parser.add_argument("--resubmits", type=int, default=1, metavar="N",
                        help="execute_plan's goal sent again up to N times to the planner "
                        "restarted after its death (default 1; 0: never)")  # fmt: skip
    return parser.parse_args(argv)


def default_switching() -> str:
    """The planner node's switching mode; `learned` (the shipped models) when it names the
    demonstrations but their skill dataset has not been made on this machine."""
    from svip.launch.spec import node_parameters

    params = node_parameters("nodes/planner.yaml", "planner")
    switching = params.get("switching", "demonstrations")
    dataset = Path(params.get("dataset") or "data/skills")
    dataset = dataset if dataset.is_absolute() else ROOT / dataset
    if switching == "demonstrations" and not (dataset / "skill_dataset.npz").is_file():
        print(f"[main] no skill dataset in {dataset} (svip demos + svip segment make it): "
              "the planner samples switching conditions from the learned generators")  # fmt: skip
        return "learned"
    return switching


def perceived(session: GraphSession, timeout: float, settle_s: float = 0.5) -> DetectedObjects:
    """A perception/objects message that shows objects, received at least settle_s after
    the reset (earlier ones may still be of the scene before it)."""
    latest: list[DetectedObjects] = []
    after = time.monotonic() + settle_s

    def keep(msg: DetectedObjects) -> None:
        if time.monotonic() >= after:
            latest.append(msg)

    sub = session.node.create_subscription(DetectedObjects, "perception/objects", keep, RELIABLE)
    try:
        session._wait(lambda: any(m.objects for m in latest), timeout, "perceived objects")
        return next(m for m in reversed(latest) if m.objects)
    finally:
        session.node.destroy_subscription(sub)


def run_task(session: GraphSession, args: argparse.Namespace, out: Path) -> bool:
    reply = session.reset(args.setup, args.seed)
    print(f"[main] reset: {reply.message}", flush=True)
    if not reply.success:
        return False
    for o in perceived(session, args.timeout).objects:
        p = o.position
        print(f"[main] sees {o.name:7s} at ({p.x:+.3f}, {p.y:+.3f}, {p.z:+.3f}) m, "
              f"yaw {o.yaw:+.2f} rad, {o.num_points} points")  # fmt: skip
    planned = session.plan(args.goal, args.seed)
    print(f"[main] plan_task {args.goal}: {planned.message}", flush=True)
    if not planned.success:
        return False
    print(f"[main] plan skeleton: {' '.join(step_label(s) for s in planned.plan.steps)}")
    t0 = time.monotonic()

    def feedback(f) -> None:
        where = f"{f.step_index + 1}/{f.step_count}" if f.step_count else ""
        print(f"[main] {time.monotonic() - t0:6.1f} s  {f.status:10s} {where:5s} {f.message}",
              flush=True)  # fmt: skip

    result = session.execute(args.goal, args.seed, feedback, plan=planned.plan)
    verdict = session.judge(args.goal)  # the simulator's truth, for this report only
    executed = " ".join(step_label(s) for s in result.executed_plan.steps)
    print(f"[main] outcome, as the robot saw it: {'SUCCESS' if result.success else 'FAILURE'}: "
          f"{result.message}")  # fmt: skip
    print(f"[main] executed {result.steps_executed} steps, {result.replans} replans, planning "
          f"{result.planning_time:.2f} s; last plan: {executed}")  # fmt: skip
    print(f"[main] {verdict_line(verdict, time.monotonic() - t0)}")
    picture = out / f"{args.setup}-{args.seed}-final.png"
    shot = session.snapshot(picture.resolve())
    print(f"[main] picture of the final scene: {shot.message}")
    return bool(result.success and verdict.trial_success and shot.success)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out = (ROOT / args.out) if not Path(args.out).is_absolute() else Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    args.switching = args.switching or default_switching()
    overrides = {"sim_bridge": {"mode": args.mode, "on_limit": "clip"}}
    if args.switching:
        overrides["planner"] = {"switching": args.switching}
    try:
        spec = with_parameters(load_graph(args.graph), overrides)
    except ValueError as exc:
        print(f"[main] failed: {exc}")
        return 2
    log_dir = out / "logs" / time.strftime("%Y%m%d-%H%M%S")
    log_dir.mkdir(parents=True, exist_ok=True)
    graph_out = (log_dir / "graph.out").open("w")
    hosts = [h.strip() for h in args.host.split(",") if h.strip()] if args.host else None
    ok = False
    try:
        session = GraphSession(
            spec, log_dir, output=graph_out, timeout_s=args.timeout, hosts=hosts,
            resubmits=args.resubmits,
        )  # fmt: skip
    except ValueError as exc:  # svip.launch.LaunchError: a host the graph has not
        print(f"[main] failed: {exc}")
        graph_out.close()
        return 2
    try:
        print(f"[main] starting graph {spec.name} ({', '.join(n.name for n in spec.nodes)}); "
              f"node output in {log_dir}/", flush=True)  # fmt: skip
        session.start()
        session.wait_ready()
        ok = run_task(session, args, out)
    except (TimeoutError, RuntimeError, ValueError) as exc:
        print(f"[main] failed: {exc}")
    except KeyboardInterrupt:
        print("[main] interrupted")
    finally:
        session.close()
        graph_out.close()
        print(f"[main] graph stopped: {', '.join(session.exit_codes())}")
    print(f"[main] {'done' if ok else 'FAILED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
