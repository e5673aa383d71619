"""Training sweeps (`svip train --sweep NAME=V1,V2 ...`): one training per combination of the
values given, each a Ray task of one CPU that trains into a folder of its own under --out, with
its manifest (whose command trains that folder alone again) and its output in train.log;
sweep.json in --out lists the runs: their values, exit codes, times and final losses.

Rules, and why:
- A run is a whole `svip train` with some options set: the same checks and files as a training
  on its own, and a folder that `svip eval --models` takes as it is.
- NAME is seed, head, max-steps, or SECTION.KEY as --set takes it (svip.learning.overrides).
  Every value is checked before any run starts: a typo in the last one wastes no training.
- A folder is named by its values (seed-1_policy.lr-0.0003): the same sweep again writes the
  same folders, each run replacing its own parts.
- A run that fails (its exit code, an exception, a worker that died) is a failed entry of
  sweep.json and the others go on; the command then exits 1.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from svip.learning.overrides import RunOverride
from svip.learning.policy import HEADS

SWEEP_FILE = "sweep.json"
# the options a sweep may vary besides --set's keys, with the attribute they set
OPTIONS = {"seed": "seed", "head": "head", "max-steps": "max_steps"}
_SAFE = re.compile(r"[A-Za-z0-9.+-]+")  # a value must name a folder as it is


@dataclass(frozen=True)
class SweepRun:
    """One combination: (name, value) per swept name, in the order of the --sweep options."""

    values: tuple[tuple[str, str], ...]

    @property
    def folder(self) -> str:
        return "_".join(f"{name}-{value}" for name, value in self.values)


def parse_axis(text: str, learning: dict[str, Any]) -> tuple[str, tuple[str, ...]]:
    """NAME=V1,V2,... -> (NAME, values), each value checked as the option would check it."""
    name, sep, listed = text.partition("=")
    name = name.strip()
    values = tuple(v.strip() for v in listed.split(",") if v.strip())
    if not sep or not name or not values:
        raise ValueError(f"--sweep {text!r}: expected NAME=V1,V2,... (e.g. seed=0,1,2)")
    if len(set(values)) < len(values):
        raise ValueError(f"--sweep {name}: a value is given twice ({listed})")
    for value in values:
        if not _SAFE.fullmatch(value):
            raise ValueError(f"--sweep {name}={value}: a value may hold letters, digits and "
                             ". + - only (it names the run's folder)")  # fmt: skip
        if name in ("seed", "max-steps"):
            if not value.isdigit() or (name == "max-steps" and int(value) < 1):
                least = 1 if name == "max-steps" else 0
                raise ValueError(f"--sweep {name}={value}: must be an integer >= {least}")
        elif name == "head":
            if value not in HEADS:
                raise ValueError(f"--sweep head={value}: choose from {', '.join(HEADS)}")
        elif "." in name:
            section, _, key = name.partition(".")
            RunOverride.of(section, key, value, learning)
        else:
            raise ValueError(f"--sweep {name}: choose from {', '.join(OPTIONS)} or a --set key "
                             "SECTION.KEY (e.g. policy.lr)")  # fmt: skip
    return name, values


def sweep_runs(texts: list[str], learning: dict[str, Any]) -> list[SweepRun]:
    """The runs of the --sweep options: every combination of their values."""
    axes = [parse_axis(text, learning) for text in texts]
    names = [name for name, _ in axes]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"--sweep {twice[0]} is given twice: list its values in one option")
    combos = itertools.product(*(values for _, values in axes))
    return [SweepRun(tuple(zip(names, combo, strict=True))) for combo in combos]


def _call(train: Callable[[SweepRun], dict[str, Any]], run: SweepRun) -> dict[str, Any]:
    return train(run)


def run_sweep(runs: list[SweepRun], train: Callable[[SweepRun], dict[str, Any]]) -> list[dict]:
    """`train(run)` of every run as a Ray task on the Ray this process is connected to; the
    entries of sweep.json in the order of `runs`, each printed as its run ends. `train`
    returns the entry's fields (`exit` among them) and must be picklable."""
    import ray

    task = ray.remote(num_cpus=1, max_retries=0)(_call)
    pending = {task.remote(train, run): run for run in runs}
    ended: dict[SweepRun, dict[str, Any]] = {}
    while pending:
        [ref], _ = ray.wait(list(pending), num_returns=1)
        run = pending.pop(ref)
        try:
            entry = ray.get(ref)
        except ray.exceptions.RayError as exc:  # an exception in the run, or its worker died
            entry = {"exit": 1, "error": str(exc).strip().splitlines()[-1]}
        ended[run] = {"folder": run.folder, "values": dict(run.values), **entry}
        verdict = "ok" if entry.get("exit") == 0 else f"FAILED ({entry.get('error', 'exit 1')})"
        print(f"sweep {len(ended)}/{len(runs)}: {run.folder} {verdict}", flush=True)
    return [ended[run] for run in runs]
