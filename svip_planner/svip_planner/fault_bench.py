"""`svip bench faults --kind node`, the graph side: the node graph of graphs/cell.yaml as
`svip eval --ros` runs it (svip_planner.ros_agent: the bridge lock-stepped, commands clipped,
learned switching conditions), each trial a reset to the fault settings' setup on the trial's
seed and one execute_plan, during which one node is SIGKILLed (svip.benchmarks.faults: when,
and how the outcome is counted). The launcher restarts it (the graph's exit policies); before
the next trial the graph must serve again. A trial that hung, or after which the graph does
not serve, has the graph launched anew."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from svip.benchmarks.faults import FaultSettings, FaultTally, Strike, classify, write_report
from svip_planner.ros_agent import RosAgent
from svip_planner.session import GraphSession

# A trial runs at most this long before its fault is due (wall s): a longer one is cut off
TRIAL_BEFORE_FAULT_S = 300.0
CONTROL = "no fault"  # the control trials' tally (--control): the same seeds, nothing killed


@dataclass
class Injection:
    """One trial's fault as it went: armed at the step it strikes in, then fired (or not)."""

    strike: Strike | None  # None: a control trial, nothing killed
    session: GraphSession
    where: str = ""
    killed_at: float | None = None
    pid: int | None = None
    ended: bool = False
    timer: threading.Timer | None = None
    failures: list[str] = field(default_factory=list)  # the executive's failed steps, in order

    def __post_init__(self) -> None:
        self.lock = threading.Lock()

    def on_feedback(self, feedback) -> None:
        if feedback.status == "failed" and feedback.message.startswith("step failed"):
            self.failures.append(feedback.message.removeprefix("step failed: ")[:100])
        if self.strike is None or feedback.status != "executing" or self.timer is not None:
            return
        if not self.strike.due(int(feedback.step_index), feedback.step_action):
            return
        self.where = f"{feedback.step_index + 1}/{feedback.step_count} {feedback.step_action}"
        self.timer = threading.Timer(self.strike.delay_s, self.fire)
        self.timer.daemon = True
        self.timer.start()

    def fire(self) -> None:
        with self.lock:
            if self.ended:
                return
            try:
                self.pid = self.session.supervisor.kill(self.strike.node)
            except ValueError:  # down already (restarting): the fault is not this trial's
                return
            self.killed_at = time.monotonic()

    def end(self) -> None:
        with self.lock:
            self.ended = True
        if self.timer is not None:
            self.timer.cancel()


class FaultBench:
    def __init__(self, settings: FaultSettings, log_dir: Path, verbose: bool = False) -> None:
        self.settings = settings
        self.log_dir = log_dir
        self.verbose = verbose
        self.session: GraphSession | None = None
        self.restarts = 3

    # -- the graph --------------------------------------------------------------------------
    def start(self) -> None:
        # every trial restarts one node once: the policies must not give up over the bench
        self.agent = RosAgent(
            switching="learned",
            perception=self.settings.perception,
            log_dir=self.log_dir,
            max_restarts=self.restarts,
        )
        self.agent.start()
        self.session = self.agent.session

    def close(self) -> None:
        if self.session is not None:
            self.agent.close()
            self.session = None

    def relaunch(self, why: str) -> None:
        print(f"  relaunching the graph: {why}", flush=True)
        self.close()
        self.start()

    # -- trials -----------------------------------------------------------------------------
    def trial(self, node: str | None, seed: int) -> tuple[str | None, str, int | None]:
        """(outcome, or None when the fault was not injected; what happened, one line; the
        killed process's id). Node None: a control trial, no fault."""
        session, settings = self.session, self.settings
        strike = Strike.draw(settings.fault(node), seed) if node else None
        started = time.monotonic()
        reply = session.reset(settings.setup, seed)
        if not reply.success:
            raise RuntimeError(f"reset_cell: {reply.message}")
        injection = Injection(strike, session)

        def feedback(f) -> None:
            if self.verbose:
                print(f"    {f.status} {f.step_index + 1}/{f.step_count} {f.message}", flush=True)
            injection.on_feedback(f)

        answered, claimed, message = True, False, ""
        try:
            result = session.execute(
                "", seed, feedback, timeout=TRIAL_BEFORE_FAULT_S + settings.hang_after_s
            )
            claimed, message = bool(result.success), result.message
        except TimeoutError as exc:
            answered, message = False, str(exc)
        except RuntimeError as exc:  # the planner (and its goal) lost: the session says so
            message = str(exc)
        finally:
            injection.end()
        ended = time.monotonic()
        if strike is None:
            after, limit, where = ended - started, TRIAL_BEFORE_FAULT_S, "no fault"
        elif injection.killed_at is None:
            return None, f"ended before the fault was due ({message})", None
        else:
            after, limit = ended - injection.killed_at, settings.hang_after_s
            where = f"killed in step {injection.where} +{strike.delay_s:.2f} s"
        answered = answered and after <= limit
        referee, denied = False, ""
        if answered and claimed:
            try:
                verdict = session.judge()
                referee, denied = bool(verdict.trial_success), verdict.reason
            except (RuntimeError, TimeoutError) as exc:
                message += f" (referee: {exc})"
        outcome = classify(answered, claimed, referee)
        if claimed and not referee:
            # the referee's reason (the goal not holding, its episode limit passed) tells a
            # wrong claim from a late one
            message += f" [claimed; the referee denies it{': ' + denied if denied else ''}]"
        since = "after the fault" if strike is not None else "after the start"
        line = f"{where}: {outcome} {after:.1f} s {since}: {message}"
        if outcome != "succeeded" and injection.failures:
            line += f" | steps failed: {'; '.join(injection.failures)}"
        return outcome, line, injection.pid

    def serve_again(self, node: str | None, killed_pid: int | None) -> str | None:
        """None once the graph serves again (the killed node restarted); else why not."""
        session = self.session
        try:
            if node is not None:
                session._wait(
                    lambda: session.pid(node) not in (None, killed_pid),
                    self.settings.serve_again_s,
                    f"{node} restarted",
                )
            session.wait_serving(self.settings.serve_again_s)
        except (TimeoutError, RuntimeError) as exc:
            return str(exc)
        return None

    def run(self, nodes: list[str], trials: int, seed: int, control: bool) -> list[FaultTally]:
        """Per node (and first, with `control`, no fault) `trials` trials with the fault
        injected, on seeds from `seed` (a trial that ended before its fault was due takes the
        next seed, up to twice as many)."""
        self.restarts = trials * 2 + 3
        tallies = ([FaultTally(CONTROL)] if control else []) + [FaultTally(n) for n in nodes]
        self.start()
        try:
            for tally in tallies:
                node = None if tally.node == CONTROL else tally.node
                print(f"{tally.node}: {trials} trials, seeds from {seed}", flush=True)
                k = 0
                while tally.trials < trials and k < 2 * trials:
                    trial_seed = seed + k
                    k += 1
                    line = self._one(tally, node, trial_seed)
                    print(f"  [{tally.node} seed {trial_seed}] {line}", flush=True)
                    tally.lines.append(line)
                print(tally.summary(), flush=True)
        finally:
            self.close()
        return tallies

    def _one(self, tally: FaultTally, node: str | None, seed: int) -> str:
        """Run one trial into `tally` (the graph relaunched if it hung); its line."""
        started = time.monotonic()
        outcome, line, killed_pid = self.trial(node, seed)
        line += f" ({time.monotonic() - started:.0f} s trial)"
        if outcome is None:
            tally.not_injected += 1
            return line
        why = "the trial hung" if outcome == "hung" else self.serve_again(node, killed_pid)
        if why is not None and outcome != "hung":
            line += f"; the graph did not serve again: {why}"
            outcome = "hung"
        tally.add(outcome)
        if why is not None:
            self.relaunch(why)
        return line


def run(
    kind: str,
    nodes: list[str] | None,
    trials: int,
    seed: int,
    json_path: str | None,
    verbose: bool = False,
    control: bool = False,
    world: list[str] | None = None,
) -> int:
    """`svip bench faults --kind node|all`: the node faults through the graph; with `all`, then
    the world faults in process (svip.benchmarks.world_faults, `world`: those named), one
    report."""
    settings = FaultSettings.load()
    names = nodes or [f.node for f in settings.nodes]
    for name in names:
        settings.fault(name)  # ValueError naming the node
    if kind == "all":
        for name in world or ():
            settings.world_fault(name)  # ... or the world fault, before any trial
    root = Path(__file__).resolve().parents[2]
    bench = FaultBench(settings, root / "runs" / "bench-faults", verbose)
    print(
        f"faults: kind {kind}, setup {settings.setup}, perception {settings.perception}, "
        f"nodes {', '.join(names)}, {trials} trials each from seed {seed}",
        flush=True,
    )
    tallies = bench.run(names, trials, seed, control)
    print("node faults (SIGKILL during execute_plan):")
    for tally in tallies:
        print(f"  {tally.summary()}")
    faults = [t for t in tallies if t.node != CONTROL]
    if kind == "all":
        from svip.benchmarks import world_faults

        world_tallies = world_faults.run(trials, seed, world, verbose)
        print("node faults (SIGKILL during execute_plan):")
        for tally in faults:
            print(f"  {tally.summary()}")
        world_faults.print_tallies(world_tallies)
        faults += world_tallies
    if json_path:
        baseline = next((t for t in tallies if t.node == CONTROL), None)
        path = write_report(json_path, kind, seed, settings.setup, faults, baseline)
        print(f"wrote {path}")
    return 0
