"""The scripted demonstrations by name (config/tasks.yaml `demo.script`): each name's settings
class, loaded from the task's `demo.config` file, is the task's `Script` (svip.demos.scripted)."""

from __future__ import annotations

from collections.abc import Callable

from svip.cell.tasks import TaskSpec, task_spec
from svip.demos.handoff import HandoffConfig
from svip.demos.scripted import DemoConfig, Script

# tasks.yaml `demo.script` -> the loader of its settings file
SCRIPTS: dict[str, Callable[[str], Script]] = {
    "insertion": DemoConfig.load,
    "handoff": HandoffConfig.load,
}


def task_script(task: str | TaskSpec | None = None) -> Script:
    """The scripted demonstration of a task (None: the default task) with its settings; a
    ValueError names the known scripts."""
    spec = task if isinstance(task, TaskSpec) else task_spec(task)
    demo = spec.demo_spec()
    name = demo.script
    if name not in SCRIPTS:
        raise ValueError(
            f"task {spec.name!r}: unknown demo script {name!r} (known: {', '.join(SCRIPTS)})"
        )
    return SCRIPTS[name](demo.config)
