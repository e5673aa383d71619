"""Table-to-Bin's planning time against the number of objects (3..8): for each count and scene,
each cube's placement planned alone from the first scene as perceived (what the executive's
agenda plans, docs/decisions.md), and the whole goal planned at once within a limit (what the
agenda replaces). Prints a table and writes the JSON and a PNG plot beside --json."""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from svip.files import write_atomic, write_json_atomic

TASK, SETUP = "clearance", "table-to-bin"
COUNTS = tuple(range(3, 9))


def _agent(count: int, perception: str):
    from svip.commands.eval_svip import build_agent

    args = argparse.Namespace(
        task=TASK, setup=f"{SETUP}:{count}", switching="learned", models=None, skills=None,
        perception=perception, verbose=False, region=[], goal=None, agent="svip", ros=False,
        ablate=None, episode_limit=None,
    )  # fmt: skip
    return build_agent(args)


def _first_scene(count: int, seed: int, perception):
    from svip.cell.bridge import CellBridge
    from svip.execution.cell import InProcessCell

    bridge = CellBridge(f"{SETUP}:{count}", seed, on_limit="clip", task=TASK)
    try:
        scene, _ = InProcessCell(bridge, profile=perception, seed=seed).observe()
        return scene
    finally:
        bridge.close()


def measure(count: int, seed: int, whole_limit_s: float, perception: str) -> dict:
    """One scene of `count` cubes: each placement's planning alone, and the whole goal's."""
    from svip.cell.setups import setup_goal
    from svip.execution.executive import goal_agenda

    agent = _agent(count, perception)
    scene = _first_scene(count, seed, agent.perception)
    goal = setup_goal(f"{SETUP}:{count}", TASK)
    placements = []
    for literal in goal_agenda(goal, 1) or (goal,):
        t0 = time.perf_counter()
        result = agent.planner.plan(scene, literal, time_limit=whole_limit_s, seed=seed)
        placements.append(
            {
                "goal": literal,
                "solved": result.solved,
                "planning_s": time.perf_counter() - t0,
                "actions": len(result.plan.steps) if result.solved else None,
            }
        )
    t0 = time.perf_counter()
    whole = agent.planner.plan(scene, goal, time_limit=whole_limit_s, seed=seed)
    return {
        "objects": count,
        "seed": seed,
        "placements": placements,
        "whole": {"solved": whole.solved, "planning_s": time.perf_counter() - t0},
    }


def summary_rows(scenes: list[dict]) -> list[dict]:
    """Per object count: per-placement planning (median, max, solved share), the agenda's total
    per scene (median), the whole goal's solved share and median time."""
    rows = []
    for count in sorted({s["objects"] for s in scenes}):
        of = [s for s in scenes if s["objects"] == count]
        each = [p["planning_s"] for s in of for p in s["placements"]]
        solved = [p["solved"] for s in of for p in s["placements"]]
        totals = [sum(p["planning_s"] for p in s["placements"]) for s in of]
        rows.append(
            {
                "objects": count,
                "scenes": len(of),
                "placement_median_s": statistics.median(each),
                "placement_max_s": max(each),
                "placements_solved": sum(solved) / len(solved),
                "agenda_total_median_s": statistics.median(totals),
                "whole_solved": sum(s["whole"]["solved"] for s in of) / len(of),
                "whole_median_s": statistics.median(s["whole"]["planning_s"] for s in of),
            }
        )
    return rows


def table(rows: list[dict], whole_limit_s: float) -> str:
    lines = [
        "| objects | scenes | a placement: median / max (s) | placements planned | agenda total "
        f"(s) | whole goal planned within {whole_limit_s:.0f} s | whole goal median (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['objects']} | {r['scenes']} | {r['placement_median_s']:.2f} / "
            f"{r['placement_max_s']:.2f} | {100 * r['placements_solved']:.0f} % | "
            f"{r['agenda_total_median_s']:.1f} | {100 * r['whole_solved']:.0f} % | "
            f"{r['whole_median_s']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def plot(rows: list[dict], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = [r["objects"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot(counts, [r["placement_median_s"] for r in rows], "o-", label="a placement (median)")
    ax.plot(counts, [r["placement_max_s"] for r in rows], "^:", label="a placement (max)")
    ax.plot(counts, [r["agenda_total_median_s"] for r in rows], "s-", label="agenda total")
    ax.plot(counts, [r["whole_median_s"] for r in rows], "x--", label="whole goal at once")
    ax.axhline(10.0, color="grey", lw=0.8)
    ax.set_xlabel("objects (cubes)")
    ax.set_ylabel("planning time (s)")
    ax.set_title("Table-to-Bin: planning time against objects")
    ax.legend(fontsize=8)
    fig.tight_layout()
    write_atomic(path, lambda p: fig.savefig(p, dpi=110))
    plt.close(fig)
    return path


def run(seed: int, scenes: int, json_path: str | None, perception: str, whole_limit_s: float):
    from svip.learning.fitting import use_configured_threads

    use_configured_threads()
    measured = []
    for count in COUNTS:
        for k in range(scenes):
            m = measure(count, seed + k, whole_limit_s, perception)
            each = ", ".join(f"{p['planning_s']:.1f}" for p in m["placements"])
            print(
                f"{count} objects, seed {seed + k}: placements {each} s "
                f"({sum(p['solved'] for p in m['placements'])}/{count} planned); whole goal "
                f"{'planned' if m['whole']['solved'] else 'not planned'} in "
                f"{m['whole']['planning_s']:.1f} s",
                flush=True,
            )
            measured.append(m)
    rows = summary_rows(measured)
    print(table(rows, whole_limit_s), end="")
    if json_path:
        path = Path(json_path)
        doc = {"seed": seed, "scenes": scenes, "perception": perception,
               "whole_limit_s": whole_limit_s, "rows": rows, "measured": measured}  # fmt: skip
        write_json_atomic(path, doc, indent=1)
        print(f"wrote {path} and {plot(rows, path.with_suffix('.png'))}")
    return 0
