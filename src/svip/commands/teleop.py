"""`svip teleop`: teach by teleoperation. An operator drives either gripper in Cartesian steps
through the cell's IK and opens and closes it (config/teleop.yaml's keys), from the terminal or
from a key script; the episode is recorded as `svip demos` records its scripted ones, into
DIR/episode_SSSS with DIR/index.json, so `svip segment DIR` takes it like theirs. `--typed N`
records N episodes of the handoff an operator could have typed (svip.teleop.typed_handoff):
each one's key script is written to DIR/keys/ and then replayed from that file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from svip.cell.setups import sample_setup, setup_names
from svip.cell.tasks import task_registry

TYPED_TASKS = ("handoff",)  # tasks with a typed operator


def add_arguments(parser: argparse.ArgumentParser) -> None:
    tasks = task_registry()
    parser.description = (__doc__ or "").split("\n\n")[0].replace("\n", " ")
    parser.add_argument(
        "--task", default=tasks.default.name, choices=tasks.names,
        help=f"the cell task (tasks.yaml; default {tasks.default.name})",
    )  # fmt: skip
    parser.add_argument("--setup", default="id", help="a setup of the task (id)")
    parser.add_argument(
        "--seed", type=int, default=0,
        help="the placement's seed in the demonstrations' stream (0; with --typed the first)",
    )  # fmt: skip
    parser.add_argument("--out", required=True, help="dataset folder of the episodes")
    parser.add_argument(
        "--keys", default=None, metavar="FILE",
        help="replay this key script ('-': standard input) instead of reading the terminal",
    )  # fmt: skip
    parser.add_argument(
        "--typed", type=int, default=None, metavar="N",
        help=f"record N successful typed episodes ({', '.join(TYPED_TASKS)}), seeds from --seed",
    )  # fmt: skip
    parser.add_argument(
        "--max-attempts", type=int, default=None, help="with --typed: give up after this many seeds"
    )
    parser.add_argument(
        "--keep-failed", action="store_true",
        help="keep the bag of an episode whose task did not succeed (marked so in the index)",
    )  # fmt: skip
    parser.add_argument("--noise", action="store_true", help="apply the depth noise model")


def _typed(args, task, recorder, out: Path, done: set[int]) -> int:
    from svip.teleop.keys import format_key_script, parse_key_script
    from svip.teleop.record import add_to_index
    from svip.teleop.typed_handoff import describe, handoff_presses

    keys_dir = out / "keys"
    keys_dir.mkdir(parents=True, exist_ok=True)
    ok = add_to_index(out)
    wanted = args.typed - ok
    attempts = failures = 0
    limit = args.max_attempts or 2 * args.typed
    for seed in range(args.seed, args.seed + limit):
        if wanted <= 0:
            break
        if seed in done:
            continue
        placement = sample_setup(args.setup, seed, "demonstrations", task.name)
        presses = handoff_presses(placement, recorder.cell.start_command, recorder.settings)
        script = keys_dir / f"episode_{seed:04d}.keys"
        note = f"typed {task.name}, setup {args.setup}, seed {seed}: {len(presses)} presses"
        script.write_text(
            format_key_script(presses, [note, describe(presses, recorder.settings.keys)])
        )
        replayed = parse_key_script(script.read_text(), recorder.settings.keys, str(script))
        episode = recorder.record(
            args.setup, seed, out / f"episode_{seed:04d}", replayed, args.keep_failed
        )
        attempts += 1
        failures += not episode.success
        wanted -= episode.success
        ok = add_to_index(out, episode)
        print(episode.describe(task.name), flush=True)
    rate = 100.0 * (attempts - failures) / attempts if attempts else 100.0
    print(
        f"typed teleoperation: {attempts - failures}/{attempts} succeeded ({rate:.0f}%); "
        f"{ok} successful episodes in {out}"
    )
    return 0 if ok >= args.typed else 1


def run(args: argparse.Namespace) -> int:
    from svip.teleop.record import TeleopRecorder

    task = task_registry()[args.task]
    if args.setup not in setup_names(task.name):
        known = ", ".join(setup_names(task.name))
        print(f"svip teleop: task {task.name} has no setup {args.setup!r} (its setups: {known})")
        return 2
    if args.typed is not None and (args.typed <= 0 or task.name not in TYPED_TASKS):
        print(f"svip teleop: --typed takes N > 0 and a task of {', '.join(TYPED_TASKS)}")
        return 2
    if args.typed is not None and args.keys is not None:
        print("svip teleop: --typed writes its own key scripts; leave out --keys")
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    done = {int(p.name.split("_")[1]) for p in out.glob("episode_[0-9]*") if p.is_dir()}
    recorder = TeleopRecorder(task.name, noise=args.noise)
    try:
        if args.typed is not None:
            return _typed(args, task, recorder, out, done)
        return _one(args, recorder, out)
    finally:
        recorder.close()


def _one(args, recorder, out: Path) -> int:
    from svip.teleop.keys import parse_key_script
    from svip.teleop.record import add_to_index
    from svip.teleop.terminal import Aborted, drive_from_terminal

    path = out / f"episode_{args.seed:04d}"
    if path.exists():
        print(f"svip teleop: {path} exists already (another --seed, or another --out)")
        return 2
    if args.keys is not None:
        name = "standard input" if args.keys == "-" else args.keys
        try:
            text = sys.stdin.read() if args.keys == "-" else Path(args.keys).read_text()
            drive = parse_key_script(text, recorder.settings.keys, name)
        except (OSError, ValueError) as exc:
            print(f"svip teleop: {exc}")
            return 2
    elif sys.stdin.isatty():
        drive = drive_from_terminal
    else:
        print("svip teleop: no terminal to read keys from; give a key script with --keys")
        return 2
    try:
        episode = recorder.record(args.setup, args.seed, path, drive, args.keep_failed)
    except Aborted as exc:
        print(f"svip teleop: {exc}; nothing recorded")
        return 1
    add_to_index(out, episode)
    print(episode.describe(recorder.cell.task.name))
    return 0 if episode.success else 1
