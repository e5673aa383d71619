"""The `svip` command line: one sub-command per module in svip.commands."""

from __future__ import annotations

import argparse
import importlib
import signal
import sys

from svip.files import FileError, one_line

# name -> (module under svip.commands, one-line help). Modules are imported only when used, so
# `svip --help` stays fast and a broken optional part does not break the others.
COMMANDS: dict[str, tuple[str, str]] = {
    "launch": ("launch", "start a node graph from a YAML file, each node its own process"),
    "console": ("console", "the operator's console in the browser: live view, plan, stop, replay"),
    "render": ("render", "draw a seeded setup of the simulated cell into a PNG"),
    "demos": ("demos", "record scripted demonstrations as rosbag2 (mcap) episodes"),
    "teleop": ("teleop", "teach by teleoperation: drive the grippers by keys, record episodes"),
    "segment": ("segment", "scene graph sequences, skeletons, PDDL and the skill dataset"),
    "graph": ("graph", "draw a demonstration's event-driven scene graph sequence into a PNG"),
    "bench": ("bench", "run a benchmark that prints figures (cell, ...)"),
    "train": ("train", "train the learned models of the bimanual skill from the demonstrations"),
    "eval": ("eval_skill", "seeded rollouts: SViP on a setup (--setup), or a skill (--skill)"),
    "tables": ("tables", "the paper's Tables I and II: every agent, every setup, held-out seeds"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="svip",
        description=(
            "SViP for the ALOHA cell: sequencing learned bimanual skills with planned motions."
        ),
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_module, help_text) in COMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    return parser


def main(argv: list[str] | None = None) -> int:
    if argv is None:  # this process is the svip program (not a caller's in-process main(...))
        # SIGINT stops every command, as Ctrl-C does, even one started where SIGINT is
        # ignored (a background job of a shell without job control inherits it ignored): a
        # run would go on to its end, deaf to the interrupt a user or a supervisor sends
        signal.signal(signal.SIGINT, signal.default_int_handler)
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0
    name = argv[0]
    if name not in COMMANDS:
        parser.error(f"unknown command '{name}' (choose from {', '.join(COMMANDS)})")
    sub_parser = argparse.ArgumentParser(prog=f"svip {name}", description=COMMANDS[name][1])
    # a file that cannot be used (a corrupt bag, a truncated checkpoint, a malformed config,
    # read on import, while building the options or running) is one line naming it, not a
    # traceback
    try:
        module = importlib.import_module(f"svip.commands.{COMMANDS[name][0]}")
        module.add_arguments(sub_parser)
        args = sub_parser.parse_args(argv[1:])
        return int(module.run(args) or 0)
    except FileError as exc:
        print(f"svip {name}: {one_line(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
