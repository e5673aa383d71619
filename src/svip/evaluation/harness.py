"""The evaluation harness: seeded trials of an agent on a setup, one record per trial, and the
metrics of PROTOCOL.md (success rate, executed sequence length, planning time per trial).
Any agent with `run_trial(setup, seed) -> TrialRecord` fits: SViP, and later the end-to-end
Diffusion Policy and ACT baselines, so that all run on the same seeds in one run."""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Protocol

from tqdm import tqdm

from svip.files import write_json_atomic

PLANNING_LIMIT_S = 60.0  # a trial whose planning exceeds this is a failure (PROTOCOL.md)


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


class Agent(Protocol):
    name: str

    def run_trial(self, setup: str, seed: int) -> TrialRecord: ...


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
        "records": [asdict(r) for r in records],
    }


def run_trials(agent: Agent, setup: str, seeds: Iterable[int], progress: bool = True) -> dict:
    seeds = list(seeds)
    records = []
    bar = tqdm(seeds, desc=f"{agent.name} {setup}", unit="trial", disable=not progress)
    for seed in bar:
        t0 = time.perf_counter()
        try:
            record = agent.run_trial(setup, seed)
        except Exception as exc:  # a crash of one trial is a failed trial, not a lost run
            record = TrialRecord(setup, seed, False, 0, 0.0, message=f"crashed: {exc!r}")
        record.wall_time = time.perf_counter() - t0
        if record.planning_time > PLANNING_LIMIT_S:
            record.success = False
            record.message = f"planning took {record.planning_time:.1f} s > {PLANNING_LIMIT_S} s"
        records.append(record)
        done = sum(r.success for r in records)
        bar.set_postfix(success=f"{done}/{len(records)}")
        if not progress:
            print(
                f"{setup} seed {seed}: {'ok' if record.success else 'FAIL'} "
                f"({record.sequence_length} steps, plan {record.planning_time:.2f} s) "
                f"{record.message}",
                flush=True,
            )
    return summarize(agent.name, setup, records)


def markdown(summaries: list[dict]) -> str:
    lines = [
        "| agent | setup | trials | success % | sequence length | planning time (s) |",
        "|---|---|---|---|---|---|",
    ]
    for s in summaries:
        lines.append(
            f"| {s['agent']} | {s['setup']} | {s['trials']} | {100 * s['success_rate']:.0f} | "
            f"{s['mean_sequence_length']:.1f} | {s['mean_planning_time_s']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def write_json(path: str | Path, document: dict) -> Path:
    return write_json_atomic(path, document)
