"""The evaluation harness: seeded trials of an agent on a setup, one record per trial, and the
metrics of docs/evaluation.md (success rate as the referee judges it, executed sequence length,
planning time, control steps and simulated time per trial). Any agent with
`run_trial(setup, seed) -> TrialRecord` fits: SViP and the end-to-end Diffusion Policy and ACT
baselines, so that all run on the same seeds, referee and episode limit in one run."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Protocol

from tqdm import tqdm

from svip.evaluation.referee import RefereeSettings
from svip.files import write_json_atomic


@dataclass
class TrialRecord:
    setup: str
    seed: int
    success: bool
    sequence_length: int
    planning_time: float
    plan: list[str] = field(default_factory=list)
    message: str = ""
    replans: int = 0
    wall_time: float = 0.0
    control_steps: int = 0  # every executed control step of the trial, replans included
    sim_time: float = 0.0  # simulated seconds those steps took
    obstacle_contacts: list[str] = field(default_factory=list)  # the referee's, "pole-<geom>"
    # the agent's own verdict, from what it perceived (None: an agent that judges nothing);
    # the referee's `success` may differ: an insertion done but not seen as done, or the reverse
    agent_verdict: bool | None = None
    # every plan of the trial in order (the first and each replan's), as action labels; `plan`
    # is the last of them (e.g. whether a replan moved the pole shows only here)
    plans: list[list[str]] = field(default_factory=list)

    @classmethod
    def from_dict(cls, row: dict) -> TrialRecord:
        """A record from its asdict() form (a trial log's line, a summary's `records`)."""
        return cls(**{k: v for k, v in row.items() if k in cls.__dataclass_fields__})


class Agent(Protocol):
    name: str

    def run_trial(self, setup: str, seed: int) -> TrialRecord: ...


class Pool(Protocol):
    """Agents on several workers (svip.evaluation.workers.TrialPool): `trials` yields each
    seed's record (run_one's) as its trial ends, in any order."""

    name: str

    def trials(
        self, setup: str, seeds: list[int], planning_limit_s: float
    ) -> Iterator[TrialRecord]: ...


def summarize(agent: str, setup: str, records: list[TrialRecord]) -> dict:
    n = len(records)
    ok = [r for r in records if r.success]
    return {
        "agent": agent,
        "setup": setup,
        "trials": n,
        "success_rate": len(ok) / n if n else 0.0,
        "mean_sequence_length": sum(r.sequence_length for r in records) / n if n else 0.0,
        "mean_planning_time_s": sum(r.planning_time for r in records) / n if n else 0.0,
        "mean_control_steps": sum(r.control_steps for r in records) / n if n else 0.0,
        "mean_sim_time_s": sum(r.sim_time for r in records) / n if n else 0.0,
        "obstacle_contact_trials": sum(bool(r.obstacle_contacts) for r in records),
        # trials where the agent's own verdict differed from the referee's
        "verdict_disagreements": sum(
            r.agent_verdict is not None and r.agent_verdict != r.success for r in records
        ),
        "records": [asdict(r) for r in records],
    }


def run_one(agent: Agent, setup: str, seed: int, planning_limit_s: float) -> TrialRecord:
    """One trial: a crash fails it, planning past `planning_limit_s` fails it too."""
    t0 = time.perf_counter()
    try:
        record = agent.run_trial(setup, seed)
    except Exception as exc:  # a crash of one trial is a failed trial, not a lost run
        record = TrialRecord(setup, seed, False, 0, 0.0, message=f"crashed: {exc!r}")
    record.wall_time = time.perf_counter() - t0
    if record.planning_time > planning_limit_s:
        record.success = False
        record.message = f"planning took {record.planning_time:.1f} s > {planning_limit_s} s"
    return record


def run_trials(
    agent: Agent | Pool,
    setup: str,
    seeds: Iterable[int],
    progress: bool = True,
    planning_limit_s: float | None = None,
    on_record: Callable[[TrialRecord], None] | None = None,
) -> dict:
    """Run one trial per seed (run_one), in this process or, given a Pool
    (svip.evaluation.workers), on its workers; the summary's records are in seed order either
    way. `on_record` gets each record as its trial ends."""
    if planning_limit_s is None:
        planning_limit_s = RefereeSettings.load().planning_limit_s
    seeds = list(seeds)
    if hasattr(agent, "trials"):
        ended = agent.trials(setup, seeds, planning_limit_s)
    else:
        ended = (run_one(agent, setup, seed, planning_limit_s) for seed in seeds)
    records = []
    bar = tqdm(total=len(seeds), desc=f"{agent.name} {setup}", unit="trial", disable=not progress)
    try:
        for record in ended:
            records.append(record)
            if on_record is not None:
                on_record(record)
            bar.update(1)
            bar.set_postfix(success=f"{sum(r.success for r in records)}/{len(records)}")
            if not progress:
                print(
                    f"{setup} seed {record.seed}: {'ok' if record.success else 'FAIL'} "
                    f"({record.sequence_length} steps, plan {record.planning_time:.2f} s, "
                    f"{record.sim_time:.1f} s simulated) "
                    f"{record.message}",
                    flush=True,
                )
    finally:
        bar.close()
    order = {seed: i for i, seed in enumerate(seeds)}
    records.sort(key=lambda r: order[r.seed])
    return summarize(agent.name, setup, records)


def markdown(summaries: list[dict]) -> str:
    lines = [
        "| agent | setup | trials | success % | sequence length | planning time (s) "
        "| control steps | simulated time (s) | obstacle contact trials | agent's verdict wrong |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summaries:
        lines.append(
            f"| {s['agent']} | {s['setup']} | {s['trials']} | {100 * s['success_rate']:.0f} | "
            f"{s['mean_sequence_length']:.1f} | {s['mean_planning_time_s']:.2f} | "
            f"{s.get('mean_control_steps', 0.0):.0f} | {s.get('mean_sim_time_s', 0.0):.1f} | "
            f"{s.get('obstacle_contact_trials', 0)} | {s.get('verdict_disagreements', 0)} |"
        )
    return "\n".join(lines) + "\n"


def write_json(path: str | Path, document: dict) -> Path:
    return write_json_atomic(path, document)
