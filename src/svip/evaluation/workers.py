"""Trials fanned out over Ray (`svip eval --workers N`, `svip tables --workers N`): one Ray actor
per worker builds its agent once and keeps its models loaded across trials; the driver hands
each idle worker the next seed and takes the records as they end (svip.evaluation.harness puts
them back in seed order), so a run's records are the serial run's for the same seeds.

Rules, and why:
- A trial's outcome must not depend on the process that runs it. The planner's search visits
  sets of names in hash order, so its plans depend on the process's PYTHONHASHSEED: every
  worker is started with the driver's PYTHONHASHSEED, or `hash_seed` of evaluation.yaml's
  `workers` when the driver has none. A run with workers is thus the serial run started with
  that PYTHONHASHSEED (`PYTHONHASHSEED=0 svip eval ...`), whatever the driver's own.
- The variables that choose the configuration folder and the renderer are passed on too: on a
  cluster the workers' environment is the `ray start` shell's, not the driver's.
- Without an address a private Ray is started for the run (`address="local"`: never a cluster
  some other `ray start` left on the machine) with one CPU per worker, a small object store
  (records are a few kB) and no dashboard, and it is shut down when the run ends, by error,
  Ctrl-C or SIGTERM too (Ray turns SIGTERM into an exit). With an address the run joins that
  cluster and leaves it running.
- A worker that dies (a crash of its process, not an exception of a trial: that fails the trial
  as in the serial run) ends the run with an error; the trials already ended are on file and a
  rerun resumes from them (svip.evaluation.tables.TrialLog).
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from svip.config import ConfigError, load_yaml
from svip.evaluation.harness import Agent, TrialRecord, run_one

PASSED_ON = ("SVIP_CONFIG_DIR", "MUJOCO_GL", "PYOPENGL_PLATFORM")  # besides PYTHONHASHSEED


@dataclass(frozen=True)
class WorkerSettings:
    """config/evaluation.yaml `workers:`."""

    object_store_mib: int
    hash_seed: str

    @classmethod
    def load(cls, name: str = "evaluation.yaml") -> WorkerSettings:
        try:
            raw = load_yaml(name)["workers"]
            settings = cls(int(raw["object_store_mib"]), str(raw["hash_seed"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{name}: workers: missing or bad key ({exc})") from exc
        if settings.object_store_mib < 75:  # Ray's own floor
            raise ConfigError(f"{name}: workers.object_store_mib must be >= 75")
        return settings

    def worker_env(self) -> dict[str, str]:
        env = {k: os.environ[k] for k in PASSED_ON if k in os.environ}
        env["PYTHONHASHSEED"] = os.environ.get("PYTHONHASHSEED") or self.hash_seed
        return env


def add_worker_arguments(
    parser: argparse.ArgumentParser, what: str, workers_help: str = "", address_help: str = ""
) -> None:
    """--workers and --address, as `svip eval` and `svip tables` take them (`svip train
    --sweep` with help of its own)."""
    parser.add_argument(
        "--workers", type=int, default=1, metavar="N",
        help=workers_help or f"{what} on N Ray workers, each keeping its models loaded "
        "(default 1: in this process, without Ray, unless --address); a private local Ray "
        "unless --address",
    )  # fmt: skip
    parser.add_argument(
        "--address", default=None,
        help=address_help or "the Ray cluster to run the workers on (as `ray start --head` "
        "prints it, e.g. HOST:6379); it needs N CPUs and this checkout installed on every node",
    )  # fmt: skip


def check_workers(workers: int) -> None:
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")


def uses_ray(workers: int, address: str | None) -> bool:
    """Whether a run goes to Ray: several workers, or a cluster named (even for one worker);
    else it runs in this process, without Ray."""
    return workers > 1 or address is not None


def check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A HOST:PORT address must answer a TCP connection: ray.init waits on one that does not
    for ever (a typo hung the run, deaf even to SIGTERM). Other forms (auto, ray://) go as they
    are."""
    import socket

    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit() or "://" in address:
        return
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ValueError(f"--address {address}: no Ray cluster answers there ({exc})") from exc


class TrialWorker:
    """A Ray actor's body: the agent `make_agent()` builds, kept for every trial it is given."""

    def __init__(self, make_agent: Callable[[], Agent]) -> None:
        self.agent, self.error = None, ""
        try:
            self.agent = make_agent()
        except (ValueError, FileNotFoundError) as exc:  # bad input: the driver reports it
            self.error = str(exc)

    def ready(self) -> tuple[str, str, Any]:
        """(error, the agent's name, its info) once it is built; an error: it was not."""
        if self.agent is None:
            return self.error, "", None
        return "", self.agent.name, getattr(self.agent, "info", None)

    def run(self, setup: str, seed: int, planning_limit_s: float) -> TrialRecord:
        return run_one(self.agent, setup, seed, planning_limit_s)


class TrialPool:
    """`workers` actors, each holding one agent of `make_agent` (a picklable callable); to
    run_trials it is an agent whose trials end in any order."""

    def __init__(self, make_agent: Callable[[], Agent], workers: int) -> None:
        import ray

        actor = ray.remote(num_cpus=1, max_restarts=0)(TrialWorker)
        self.actors = [actor.remote(make_agent) for _ in range(workers)]
        try:
            replies = ray.get([a.ready.remote() for a in self.actors])
        except ray.exceptions.RayError as exc:
            self.close()
            raise RuntimeError(f"a worker failed to start: {exc}") from exc
        errors = sorted({error for error, _, _ in replies if error})
        if errors:
            self.close()
            raise ValueError("; ".join(errors))
        _, self.name, self.info = replies[0]

    def trials(
        self, setup: str, seeds: list[int], planning_limit_s: float
    ) -> Iterator[TrialRecord]:
        """Each seed's record as its trial ends; an idle worker takes the next seed."""
        import ray

        queue, idle, running = iter(seeds), list(self.actors), {}
        while True:
            while idle:
                seed = next(queue, None)
                if seed is None:
                    break
                worker = idle.pop()
                running[worker.run.remote(setup, seed, planning_limit_s)] = (worker, seed)
            if not running:
                return
            [ended], _ = ray.wait(list(running), num_returns=1)
            worker, seed = running.pop(ended)
            try:
                record = ray.get(ended)
            except ray.exceptions.RayActorError as exc:
                raise RuntimeError(f"the worker running {setup} seed {seed} died: {exc}") from exc
            idle.append(worker)
            yield record

    def close(self) -> None:
        import ray

        for a in self.actors:
            ray.kill(a)
        self.actors = []


class RaySession:
    """A Ray connection for one command's runs; `pool(make_agent)` gives a TrialPool."""

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def pool(self, make_agent: Callable[[], Agent]) -> TrialPool:
        return TrialPool(make_agent, self.workers)


@contextmanager
def ray_session(
    workers: int, address: str | None = None, settings: WorkerSettings | None = None
) -> Iterator[RaySession]:
    """Ray up for the block, a local one unless `address` names a cluster; shut down after it."""
    import ray

    check_workers(workers)
    settings = settings or WorkerSettings.load()
    runtime_env = {"env_vars": settings.worker_env()}
    if address is None:
        # a private Ray reports no usage statistics unless the user asked it to
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        ray.init(
            address="local",
            num_cpus=workers,
            object_store_memory=settings.object_store_mib * 2**20,
            include_dashboard=False,
            runtime_env=runtime_env,
            logging_level="WARNING",
        )
    else:
        check_reachable(address)
        try:
            ray.init(address=address, runtime_env=runtime_env, logging_level="WARNING")
        except ConnectionError as exc:
            hint = "a cluster that authenticates by token needs RAY_AUTH_MODE=token and its token"
            raise ValueError(f"--address {address}: {exc} ({hint})") from exc
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        if cpus < workers:  # the actors would wait for CPUs for ever
            raise ValueError(f"--address {address}: the cluster has {cpus:g} CPUs, "
                             f"--workers {workers} needs {workers}")  # fmt: skip
        yield RaySession(workers)
    finally:
        ray.shutdown()
