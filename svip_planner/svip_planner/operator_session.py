"""`svip bench operator-session`: an operator's session on the cell graph, driven through its
services and action as an integrator's client drives them: reset_cell (the setup, the next
seed of the block), plan_task for the goal, execute_plan with that plan (the executive
replans from the scene as perceived when a step fails), in a loop until --minutes have passed
(the cycle under way finishes). Per cycle: the outcome, the wall time of each call, the plan's
steps, replans, and the referee's verdict (asked after execute_plan, for the figures only: no
node of the graph reads it). The graph's resources (svip.launch.resources) are sampled at the
start, every N cycles and at the end, and after its shutdown what it left is listed. The JSON
is rewritten after every cycle, so a session cut short keeps what it ran."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from svip.files import write_text_atomic
from svip.launch.resources import GraphResources, summary_lines
from svip_planner.session import GraphSession


@dataclass
class OperatorSession:
    """The loop on a started GraphSession; `resources` samples its nodes if given."""

    session: GraphSession
    setup: str
    goal: str
    regions: tuple[str, ...] = ()
    resources: GraphResources | None = None
    every: int = 5  # cycles between resource samples
    cycles: list[dict] = field(default_factory=list)

    def cycle(self, seed: int) -> dict:
        """One reset -> plan -> execute cycle; its record (an exception from the graph, a
        node's death that stopped it or a call unanswered, is the record's `error`)."""
        out: dict = {"seed": seed}
        started = time.monotonic()
        try:
            reset = self.session.reset(self.setup, seed)
            out["reset_s"] = round(time.monotonic() - started, 2)
            if not reset.success:
                out.update(outcome="reset failed", message=reset.message)
                return out
            asked = time.monotonic()
            plan = self.session.plan(self.goal, seed)
            out["plan_s"] = round(time.monotonic() - asked, 2)
            out["plan_steps"] = len(plan.plan.steps) if plan.success else 0
            if not plan.success:
                out.update(outcome="no plan", message=plan.message)
                return out
            sent = time.monotonic()
            result = self.session.execute(self.goal, seed, plan=plan.plan)
            out["execute_s"] = round(time.monotonic() - sent, 2)
            out.update(
                outcome="succeeded" if result.success else "failed",
                message=result.message,
                steps_executed=int(result.steps_executed),
                replans=int(result.replans),
                replanning_s=round(float(result.planning_time), 2),
            )
            verdict = self.session.judge(self.goal, self.regions)
            out["referee_success"] = bool(verdict.trial_success)
            return out
        except (RuntimeError, TimeoutError) as exc:
            out.update(outcome="error", message=str(exc))
            return out
        finally:
            out["cycle_s"] = round(time.monotonic() - started, 2)

    def run(
        self,
        seeds,
        minutes: float,
        max_cycles: int | None = None,
        on_cycle: Callable[[dict], None] | None = None,
    ) -> list[dict]:
        """Cycles on `seeds` in turn until `minutes` have passed (or `max_cycles` ran, or the
        graph stopped: an `error` whose node death stops the graph ends the session)."""
        deadline = time.monotonic() + 60.0 * minutes
        if self.resources is not None:
            self.resources.sample("start", 0)
        for seed in seeds:
            if time.monotonic() >= deadline or (max_cycles and len(self.cycles) >= max_cycles):
                break
            record = self.cycle(seed)
            self.cycles.append(record)
            count = len(self.cycles)
            if self.resources is not None and count % self.every == 0:
                self.resources.sample(f"after {count} cycles", count)
            if on_cycle is not None:
                on_cycle(record)
            if record["outcome"] == "error" and self.session.supervisor.failed_node:
                break
        if self.resources is not None:
            self.resources.sample("end", len(self.cycles))
        return self.cycles


def summary(cycles: list[dict], wall_s: float) -> dict:
    """Counts by outcome, the referee's successes, and the cycles' times."""
    outcomes: dict[str, int] = {}
    for c in cycles:
        outcomes[c["outcome"]] = outcomes.get(c["outcome"], 0) + 1
    times = sorted(c["cycle_s"] for c in cycles)
    return {
        "cycles": len(cycles),
        "wall_s": round(wall_s, 1),
        "outcomes": outcomes,
        "referee_success": sum(bool(c.get("referee_success")) for c in cycles),
        "agent_verdict_wrong": sum(
            c.get("referee_success") is not None
            and c["referee_success"] != (c["outcome"] == "succeeded")
            for c in cycles
        ),
        "cycle_s_median": times[len(times) // 2] if times else None,
        "cycle_s_max": times[-1] if times else None,
    }


def cycle_line(record: dict) -> str:
    times = " ".join(
        f"{k[:-2]} {record[k]:.1f} s" for k in ("reset_s", "plan_s", "execute_s") if k in record
    )
    referee = record.get("referee_success")
    said = "" if referee is None else f", referee {'ok' if referee else 'FAIL'}"
    return (
        f"seed {record['seed']}: {record['outcome']}{said} ({times}; "
        f"{record.get('replans', 0)} replans) {record.get('message', '')}"
    )


def run(args) -> int:
    """The command: the graph of `svip eval --ros` (graphs/cell.yaml lock-stepped, the task's
    cell and skills, --perception) started here, the loop on it, the report."""
    from svip.commands.eval_svip import build_agent

    agent = build_agent(args)  # starts the graph, as svip eval --ros does
    session = agent.session
    resources = GraphResources.of_supervisor(session.supervisor)
    loop = OperatorSession(
        session,
        args.setup,
        agent.goal or "",
        tuple(agent.regions),
        resources=resources,
        every=args.resources_every,
    )
    started = time.monotonic()
    seeds = range(args.seed, args.seed + 1_000_000)
    shutdown = None

    def report() -> dict:
        return {
            "setup": args.setup,
            "task": agent.task or "insertion",
            "perception": args.perception,
            "first_seed": args.seed,
            "minutes": args.minutes,
            "summary": summary(loop.cycles, time.monotonic() - started),
            "cycles": loop.cycles,
            "resources": {
                "every_cycles": loop.every,
                "samples": resources.samples,
                "shutdown": shutdown,
            },
        }

    def on_cycle(record: dict) -> None:
        print(cycle_line(record), flush=True)
        if args.json:
            write_text_atomic(args.json, json.dumps(report(), indent=1))

    try:
        loop.run(seeds, args.minutes, args.cycles, on_cycle=on_cycle)
    except KeyboardInterrupt:
        print("operator session: interrupted; the cycles ended are kept", flush=True)
        resources.sample("end", len(loop.cycles))
    finally:
        agent.close()
    shutdown = resources.after_shutdown()
    shutdown["shm_removed_by_launcher"] = len(session.supervisor.shm_removed)
    out = report()
    s = out["summary"]
    shown = ", ".join(f"{k} {v}" for k, v in sorted(s["outcomes"].items()))
    print(
        f"operator session: {s['cycles']} cycles in {s['wall_s'] / 60:.1f} min ({shown}); "
        f"the referee: {s['referee_success']} succeeded, the agent's verdict wrong in "
        f"{s['agent_verdict_wrong']}; cycle median {s['cycle_s_median']} s, "
        f"max {s['cycle_s_max']} s"
    )
    print("\n".join(summary_lines(resources.samples, shutdown)))
    if args.json:
        write_text_atomic(args.json, json.dumps(out, indent=1))
        print(f"wrote {Path(args.json)}")
    return 0
