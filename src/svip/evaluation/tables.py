"""The paper's Tables I and II in one run (`svip tables`): every agent on every setup with the
same held-out seeds, referee and episode limit (docs/evaluation.md), resumable, written as a
markdown table with Wilson 95 % intervals beside the paper's figures, the JSON of every trial
and a PNG bar chart.

Run state lives in the output folder, one `TrialLog` per (agent, setup): a JSON line per trial,
appended and flushed to disk as soon as the trial ends. An interrupted run started again runs
only the seeds it has no line for; a line cut short by a crash is dropped and its trial run
again. Nothing else is written until the tables, which are replaced atomically.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from svip.config import ConfigError, load_yaml
from svip.evaluation.harness import Agent, TrialRecord, run_trials, summarize
from svip.files import FileError, write_atomic, write_json_atomic, write_text_atomic

AGENT_NAMES = {"svip": "SViP", "dp": "DP", "act": "ACT"}  # the tables' column names


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a success rate (95 % for z = 1.96), as fractions."""
    if trials <= 0:
        return 0.0, 1.0
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class TableSpec:
    name: str
    setups: tuple[str, ...]
    trials: int


@dataclass(frozen=True)
class TablesSettings:
    """config/tables.yaml: where the run goes, the seeds, agents, tables and the paper's
    figures."""

    out: str
    seed: int
    agents: tuple[str, ...]
    tables: tuple[TableSpec, ...]
    quick: TableSpec
    quick_agents: tuple[str, ...]
    paper: dict[str, Any]

    @classmethod
    def load(cls, name: str = "tables.yaml") -> TablesSettings:
        raw = load_yaml(name)
        try:
            tables = tuple(
                TableSpec(str(t), tuple(spec["setups"]), int(spec["trials"]))
                for t, spec in raw["tables"].items()
            )
            quick = raw["quick"]
            settings = cls(
                out=str(raw["out"]),
                seed=int(raw["seed"]),
                agents=tuple(raw["agents"]),
                tables=tables,
                quick=TableSpec("quick", tuple(quick["setups"]), int(quick["trials"])),
                quick_agents=tuple(quick["agents"]),
                paper=dict(raw["paper"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{name}: missing or bad key ({exc})") from exc
        for agent in (*settings.agents, *settings.quick_agents):
            if agent not in AGENT_NAMES:
                raise ConfigError(f"{name}: unknown agent {agent!r} ({', '.join(AGENT_NAMES)})")
        for spec in (*tables, settings.quick):
            if spec.trials < 1:
                raise ConfigError(f"{name}: table {spec.name}: trials must be >= 1")
        return settings

    def runs(self, quick: bool) -> list[tuple[str, str, int]]:
        """(table, setup, trials) of every setup to run."""
        specs = (self.quick,) if quick else self.tables
        return [(spec.name, setup, spec.trials) for spec in specs for setup in spec.setups]


class TrialLog:
    """One agent's trials on one setup: a JSON line per trial, appended as it finishes."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def records(self) -> dict[int, dict[str, Any]]:
        """Seed -> record of every complete line; a torn last line (a crash while writing)
        is cut off the file so that the next append starts on a fresh line."""
        if not self.path.is_file():
            return {}
        out, good = {}, 0
        for number, line in enumerate(self.path.read_bytes().splitlines(keepends=True), 1):
            if not line.endswith(b"\n"):
                break
            try:
                record = json.loads(line)
                seed = int(record["seed"])
            except (ValueError, KeyError, TypeError) as exc:
                problem = f"no {exc}" if isinstance(exc, KeyError) else f"{exc}"
                raise FileError(
                    f"{self.path}: line {number} is not a trial record ({problem})",
                    "delete the file to run its trials again",
                ) from exc
            out[seed] = record
            good += len(line)
        if good < self.path.stat().st_size:
            with self.path.open("r+b") as f:
                f.truncate(good)
        return out

    def append(self, record: TrialRecord | dict[str, Any]) -> None:
        from dataclasses import asdict

        row = asdict(record) if isinstance(record, TrialRecord) else dict(record)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("a") as f:
            f.write(json.dumps(row, sort_keys=True) + "\n")
            f.flush()
            os.fsync(f.fileno())


def run_tables(
    settings: TablesSettings,
    make_agent: Callable[[str], Agent],
    out: str | Path,
    quick: bool = False,
    agents: tuple[str, ...] | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or resume) every agent on every setup; the summaries per table, setup and agent.
    `make_agent(name)` builds an agent once (its models stay loaded across setups)."""
    out = Path(out)
    agents = agents or (settings.quick_agents if quick else settings.agents)
    cells = settings.runs(quick)
    seeds_of = {setup: list(range(settings.seed, settings.seed + n)) for _, setup, n in cells}
    summaries: dict[str, dict[str, dict[str, dict[str, Any]]]] = {}
    for name in agents:
        agent = None
        try:
            for table, setup, _ in cells:
                log = TrialLog(out / name / f"{setup}.jsonl")
                done = log.records()
                todo = [s for s in seeds_of[setup] if s not in done]
                if todo:
                    agent = agent or make_agent(name)
                    print(f"{AGENT_NAMES[name]} {setup}: {len(done)} trials on file, "
                          f"{len(todo)} to run", flush=True)  # fmt: skip
                    run_trials(agent, setup, todo, progress, on_record=log.append)
                    done = log.records()
                records = [TrialRecord.from_dict(done[s]) for s in seeds_of[setup] if s in done]
                summary = summarize(AGENT_NAMES[name], setup, records)
                summaries.setdefault(table, {}).setdefault(setup, {})[name] = summary
        finally:
            if agent is not None and hasattr(agent, "close"):
                agent.close()
    return summaries


def _percent(rate: float) -> str:
    return f"{100 * rate:.0f}"


def markdown(summaries: dict[str, Any], paper: dict[str, Any], seed: int) -> str:
    """One markdown table per paper table: this project's agents with Wilson 95 % intervals
    and the paper's success rate beside each, plus the trials' means."""
    lines = []
    for table, setups in summaries.items():
        lines += [
            f"### Table {table} (seeds from {seed})",
            "",
            "| setup | agent | trials | success % [95 % CI] | paper % | sequence length "
            "| planning time (s) | control steps | simulated time (s) | obstacle contacts |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for setup, agents in setups.items():
            for name, s in agents.items():
                successes = round(s["success_rate"] * s["trials"])
                low, high = wilson_interval(successes, s["trials"])
                theirs = paper.get("success", {}).get(setup, {}).get(AGENT_NAMES[name])
                plans = name == "svip"  # the end-to-end baselines plan nothing
                length = f"{s['mean_sequence_length']:.1f}" if plans else "-"
                planning = f"{s['mean_planning_time_s']:.2f}" if plans else "-"
                lines.append(
                    f"| {setup} | {s['agent']} | {s['trials']} | {_percent(s['success_rate'])} "
                    f"[{_percent(low)}, {_percent(high)}] | {'' if theirs is None else theirs} | "
                    f"{length} | {planning} | {s['mean_control_steps']:.0f} | "
                    f"{s['mean_sim_time_s']:.1f} | {s['obstacle_contact_trials']} |"
                )
        lines.append("")
    extra = paper.get("sequence_length", {}), paper.get("planning_time_s", {})
    if any(extra):
        lines.append("Paper (SViP, Table II): " + ", ".join(
            f"{setup} {extra[0].get(setup, '-')} steps, {extra[1].get(setup, '-')} s"
            for setup in sorted(set(extra[0]) | set(extra[1]))
        ) + " (i7-13700K + RTX 3090).")  # fmt: skip
    return "\n".join(lines) + "\n"


def bar_chart(summaries: dict[str, Any], paper: dict[str, Any], path: str | Path) -> Path:
    """Success % per setup: this project's agents (solid, Wilson 95 % error bars) beside the
    paper's (hatched)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    setups = [setup for table in summaries.values() for setup in table]
    names = sorted({n for t in summaries.values() for a in t.values() for n in a},
                   key=list(AGENT_NAMES).index)  # fmt: skip
    colours = {"svip": "tab:green", "dp": "tab:blue", "act": "tab:orange"}
    width = 0.8 / (2 * len(names))
    fig, ax = plt.subplots(figsize=(1.8 + 1.6 * len(setups), 3.6))
    for i, setup in enumerate(setups):
        agents = next(t[setup] for t in summaries.values() if setup in t)
        for j, name in enumerate(names):
            x = i - 0.4 + width * (2 * j + 0.5)
            if name in agents:
                s = agents[name]
                low, high = wilson_interval(round(s["success_rate"] * s["trials"]), s["trials"])
                rate = 100 * s["success_rate"]
                ax.bar(x, rate, width, color=colours[name],
                       yerr=[[rate - 100 * low], [100 * high - rate]], capsize=2,
                       label=f"{AGENT_NAMES[name]} (this project)" if i == 0 else None)  # fmt: skip
            theirs = paper.get("success", {}).get(setup, {}).get(AGENT_NAMES[name])
            if theirs is not None:
                ax.bar(x + width, theirs, width, color=colours[name], alpha=0.35, hatch="//",
                       label=f"{AGENT_NAMES[name]} (paper)" if i == 0 else None)  # fmt: skip
    ax.set_xticks(range(len(setups)), setups)
    ax.set_ylabel("success %")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=7, ncol=2, loc="lower left")
    fig.tight_layout()

    def save(tmp: Path) -> None:
        fig.savefig(tmp, format="png", dpi=120)

    try:
        return write_atomic(path, save)
    finally:
        plt.close(fig)


def write_tables(summaries: dict[str, Any], settings: TablesSettings, out: str | Path) -> dict:
    """tables.md, tables.json (every trial's record) and tables.png in `out`."""
    out = Path(out)
    text = markdown(summaries, settings.paper, settings.seed)
    paths = {
        "markdown": write_text_atomic(out / "tables.md", text),
        "json": write_json_atomic(
            out / "tables.json", {"seed": settings.seed, "tables": summaries}
        ),
        "chart": bar_chart(summaries, settings.paper, out / "tables.png"),
    }
    return {"text": text, **{k: str(v) for k, v in paths.items()}}
