"""The plan as the operator follows it: its steps, which one runs, each step's status and the
replans, from what execute_plan's feedback and result say (docs/interfaces.md).

A plan enters either whole (a plan_task answer: steps with their arguments and sub-goals) or
as the skeleton a feedback message announces ("plan: transit(left) pick(left,socket)"), which
is all the executive tells of a replan. Feedback statuses: planning, executing, waiting,
confirmed, failed, replanning, succeeded; the result ends the run (succeeded, failed or
stopped, when the operator cancelled it)."""

from __future__ import annotations

from dataclasses import dataclass, field

# Step statuses, in the order a step goes through them.
PENDING, RUNNING, WAITING, DONE, FAILED = "pending", "running", "waiting", "done", "failed"
# Run statuses that end a run.
SUCCEEDED, STOPPED, ABORTED = "succeeded", "stopped", "failed"
FEEDBACK_STATUSES = (
    "planning", "executing", "waiting", "confirmed", "failed", "replanning", "succeeded",
)  # fmt: skip
PLAN_PREFIX = "plan: "
SHOWN_ARGUMENTS = ("?h", "?o")  # the arguments a step's label shows, as the executive's do


def step_label(action: str, arguments: dict[str, str]) -> str:
    """'pick(left,socket)': the action and its gripper and object, as feedback names steps."""
    shown = [arguments[k] for k in SHOWN_ARGUMENTS if k in arguments]
    return f"{action}({','.join(shown)})" if shown else action


@dataclass(frozen=True)
class StepView:
    """One plan step as shown: its label, whether a learned policy runs it, its sub-goal."""

    label: str
    learned: bool = False
    subgoal: tuple[str, ...] = ()

    @classmethod
    def from_arguments(
        cls, action: str, arguments: list[str], learned: bool, subgoal: list[str]
    ) -> StepView:
        """From a plan message's step: arguments as '?h=left' (a ValueError for another form)."""
        pairs = {}
        for argument in arguments:
            name, sep, value = argument.partition("=")
            if not sep or not name.startswith("?") or not value:
                raise ValueError(f"plan step {action}: argument {argument!r} is not '?name=value'")
            pairs[name] = value
        return cls(step_label(action, pairs), bool(learned), tuple(subgoal))


@dataclass(frozen=True)
class Feedback:
    """One execute_plan feedback message (step_index 0-based in the current plan)."""

    status: str
    step_index: int = 0
    step_count: int = 0
    step_action: str = ""
    message: str = ""


@dataclass
class PlanProgress:
    """The current plan and run: steps and their statuses, the run's status, replans and the
    latest messages. `status` is 'idle' before any run."""

    goal: str = ""
    steps: list[StepView] = field(default_factory=list)
    statuses: list[str] = field(default_factory=list)
    status: str = "idle"
    replans: int = 0
    message: str = ""
    log: list[str] = field(default_factory=list)
    max_log: int = 8

    def show_plan(self, goal: str, steps: list[StepView], message: str = "") -> None:
        """A new plan (none of its steps run yet)."""
        self.goal, self.steps = goal, list(steps)
        self.statuses = [PENDING] * len(self.steps)
        self.status = "planned"
        self._say(message or f"plan of {len(self.steps)} steps for {goal}")

    def start_run(self, goal: str) -> None:
        self.goal, self.status, self.replans = goal, "planning", 0
        self._say(f"execute {goal}")

    def on_feedback(self, fb: Feedback) -> None:
        """Apply one feedback message; an unknown status is a ValueError (nothing changes)."""
        if fb.status not in FEEDBACK_STATUSES:
            raise ValueError(
                f"feedback status {fb.status!r} is not one of {', '.join(FEEDBACK_STATUSES)}"
            )
        if fb.status == "planning" and fb.message.startswith(PLAN_PREFIX):
            labels = fb.message[len(PLAN_PREFIX) :].split()
            if [s.label for s in self.steps] != labels or DONE in self.statuses:
                # a replan, or a plan the console did not see whole: the skeleton is all it has
                self.steps = [StepView(label) for label in labels]
            self.statuses = [PENDING] * len(self.steps)
        elif fb.status == "replanning":
            self.replans += 1
        elif fb.status == "succeeded":
            self.statuses = [DONE] * len(self.steps)
        elif fb.status in ("executing", "waiting", "confirmed", "failed"):
            self._mark(fb)
        self.status = "executing" if fb.status == "confirmed" else fb.status
        self._say(f"{fb.status}: {fb.message}" if fb.message else fb.status)

    def _mark(self, fb: Feedback) -> None:
        if not 0 <= fb.step_index < len(self.statuses):
            return  # a step of a plan the console has not been told of
        i = fb.step_index
        for k in range(i):
            if self.statuses[k] in (PENDING, RUNNING, WAITING):
                self.statuses[k] = DONE
        self.statuses[i] = {
            "executing": RUNNING, "waiting": WAITING, "confirmed": DONE, "failed": FAILED,
        }[fb.status]  # fmt: skip

    def finish(self, success: bool, cancelled: bool, message: str) -> None:
        """The run's result: succeeded, stopped (the operator's cancel) or failed."""
        self.status = SUCCEEDED if success else STOPPED if cancelled else ABORTED
        if cancelled:
            self.statuses = [FAILED if s in (RUNNING, WAITING) else s for s in self.statuses]
        self.message = message
        self._say(f"{self.status}: {message}")

    def _say(self, line: str) -> None:
        self.message = line
        self.log = [*self.log, line][-self.max_log :]

    def rows(self) -> list[tuple[int, str, str, str]]:
        """(1-based index, label, kind, status) per step."""
        return [
            (i + 1, s.label, "policy" if s.learned else "motion", status)
            for i, (s, status) in enumerate(zip(self.steps, self.statuses, strict=True))
        ]

    def markdown(self) -> str:
        """The plan as a markdown table, with the run's status and replans above it."""
        head = f"**{self.status}**" + (f", {self.replans} replans" if self.replans else "")
        if not self.steps:
            return f"{head}\n\nno plan"
        lines = [head, "", "| # | step | kind | status |", "|---|---|---|---|"]
        rows = self.rows()
        lines += [f"| {i} | {label} | {kind} | {status} |" for i, label, kind, status in rows]
        return "\n".join(lines)
