"""`svip train --check`: whether the shipped checkpoints are reproducible from today's data.
Each manifest records the hash of the data its model was trained on (svip.learning.checkpoint
data_hash); the check rebuilds that data from the current demonstrations and skill datasets
the way training builds it (the same functions: WholeEpisodes for the baselines, the Trainer's
data steps for a skill's parts) and prints, per checkpoint, match or mismatch with both hashes
and the command that trains it anew. Training reproduces a checkpoint only from data of the
same hash, so a mismatch means: today's commands make other data (a changed recording or
perception, or other demonstrations) and the checkpoint cannot be remade by them."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from svip.files import FileError, read_json
from svip.learning.checkpoint import manifest_path

MATCH, MISMATCH, MISSING, SKIPPED = "match", "mismatch", "no data", "not recomputed"


@dataclass(frozen=True)
class Verdict:
    """One checkpoint's check: its recorded hash, today's (None where not computed)."""

    checkpoint: Path
    status: str
    recorded: str
    today: str | None
    rebuild: str
    note: str = ""

    def line(self) -> str:
        hashes = f"manifest {self.recorded}, today's data {self.today or '-'}"
        note = f"; {self.note}" if self.note else ""
        rebuild = f"rebuild: `{self.rebuild}`"
        return f"{shown(self.checkpoint)}: {self.status} ({hashes}{note}); {rebuild}"


def shown(path: Path) -> Path:
    """A path as printed: relative to the working directory where it lies under it."""
    try:
        return path.resolve().relative_to(Path.cwd())
    except ValueError:
        return path


def demos_command(folder: str | Path) -> str:
    """The command that records the demonstrations folder `folder` (the task whose demo.out
    it is; another folder: the default task's recording into it)."""
    from svip.cell.tasks import task_registry

    tasks = task_registry()
    for task in tasks.values():
        if task.demo is not None and Path(task.demo.out) == Path(folder):
            return "svip demos" + (
                "" if task.name == tasks.default.name else f" --task {task.name}"
            )
    return f"svip demos --out {folder}"


def with_seed(command: str, seed: int) -> str:
    return command + (f" --seed {seed}" if seed else "")


def check_baselines(names, root: str | Path | None, demos: str | None) -> list[Verdict]:
    """The baselines' checkpoints under `root` (baselines.yaml's out): one data build per
    distinct (demos, objects, start step, seed) of their manifests."""
    from svip.bags.index import DatasetIndexError, read_index
    from svip.baselines.checkpoints import MANIFEST, checkpoint_path
    from svip.baselines.episodes import EpisodeDataError, read_whole_episodes
    from svip.baselines.settings import BaselineSettings

    settings = BaselineSettings.load()
    built: dict[tuple, str] = {}
    out = []
    for name in names:
        folder = settings.folder(name, root)
        manifest = read_json(
            folder / MANIFEST, f"the {name} baseline's manifest",
            f"run `svip train --baseline {name}`",
        )  # fmt: skip
        seed = int(manifest.get("seed", 0))
        folder_demos = demos or str(manifest.get("demos", settings.demos))
        rebuild = with_seed(f"svip train --baseline {name}", seed)
        rebuild += (f" --out {root}" if root else "") + (f" --demos {demos}" if demos else "")
        ckpt = checkpoint_path(folder, name)
        recorded = str(manifest.get("data_hash"))
        try:
            names_now = [e.file for e in read_index(folder_demos)]
        except DatasetIndexError as exc:
            note = f"{exc.reason}: record them with `{demos_command(folder_demos)}`"
            out.append(Verdict(ckpt, MISSING, recorded, None, rebuild, note))
            continue
        wanted = list(manifest.get("episodes") or [])
        lacking = [e for e in wanted if e not in names_now]
        if lacking:
            note = (
                f"{folder_demos} holds {len(wanted) - len(lacking)} of its {len(wanted)} "
                f"episodes (first missing: {lacking[0]}): record them with "
                f"`{demos_command(folder_demos)}`"
            )
            out.append(Verdict(ckpt, MISSING, recorded, None, rebuild, note))
            continue
        objects = tuple(manifest.get("objects") or settings.objects)
        start = int(manifest.get("start_step", settings.start_step))
        key = (folder_demos, objects, start, seed)
        if key not in built:
            print(f"{name}: rebuilding its data from {folder_demos} ...", flush=True)
            try:
                whole = read_whole_episodes(
                    folder_demos, objects, settings.stored_points, settings.data_seed + seed, start
                )
            except EpisodeDataError as exc:
                out.append(Verdict(ckpt, MISSING, recorded, None, rebuild, str(exc)))
                continue
            built[key] = whole.data_hash()
        today = built[key]
        out.append(
            Verdict(ckpt, MATCH if today == recorded else MISMATCH, recorded, today, rebuild)
        )
    return out


def check_skill(
    skill: str, out: str | None, demos: str | None, skills: str | None
) -> list[Verdict]:
    """Each part of a skill's models folder against today's skill dataset and demonstrations
    (train.yaml's skill_data for the skill, or --demos/--skills)."""
    from svip.commands.train import Trainer, resolve
    from svip.learning.models_manifest import read_models_manifest

    args = argparse.Namespace(
        skill=skill, out=out, demos=demos, skills=skills, parts="q,tau,validator,policy",
        seed=0, quick=False, set=[], max_steps=None, head=None, command="svip train --check",
    )  # fmt: skip
    folder, _ = resolve(args)
    manifest = read_models_manifest(args.out, folder.name)
    flags = f"--skill {folder.name}" + (f" --out {out}" if out else "")
    verdicts = []
    try:
        trainer = Trainer(args, folder)
    except FileError as exc:
        segment = f"svip segment {args.demos} --out {args.skills}"
        note = (
            f"{exc.reason}: make it with `{segment}` (demonstrations: "
            f"`{demos_command(args.demos)}`)"
        )
        for part, record in manifest["parts"].items():
            ckpt = Path(args.out) / record["checkpoint"]
            rebuild = f"svip train {flags} --parts {part_option(part)}"
            verdicts.append(Verdict(ckpt, MISSING, str(record["data_hash"]), None, rebuild, note))
        return verdicts
    for part, record in manifest["parts"].items():
        ckpt = Path(args.out) / record["checkpoint"]
        seed = int(part_manifest(ckpt).get("seed", 0))
        rebuild = with_seed(f"svip train {flags} --parts {part_option(part)}", seed)
        recorded = str(record["data_hash"])
        if part == "validator":
            note = "its data set is built by collision checks of sampled starts (minutes)"
            verdicts.append(Verdict(ckpt, SKIPPED, recorded, None, rebuild, note))
            continue
        print(f"{folder.name} {part}: rebuilding its data ...", flush=True)
        try:
            today = trainer.data_digest(part, seed)
        except (FileError, FileNotFoundError) as exc:
            note = f"{exc}: record them with `{demos_command(args.demos)}`"
            verdicts.append(Verdict(ckpt, MISSING, recorded, None, rebuild, note))
            continue
        status = MATCH if today == recorded else MISMATCH
        verdicts.append(Verdict(ckpt, status, recorded, today, rebuild))
    return verdicts


def part_option(part: str) -> str:
    """The --parts value that trains a manifest's part (tau_<object>: tau)."""
    return "tau" if part.startswith("tau_") else "q" if part == "q_generator" else part


def part_manifest(checkpoint: Path) -> dict[str, Any]:
    path = manifest_path(checkpoint)
    return read_json(path, "a checkpoint's manifest") if path.is_file() else {}


def run_check(args: argparse.Namespace) -> int:
    """svip train --check [--baseline NAMES | --skill NAME] [--out] [--demos] [--skills]:
    the named checkpoints, else every shipped one (both baselines, every skill folder's
    models). 0 when every recomputed hash matches; 1 on a mismatch or missing data."""
    from svip.baselines import BASELINES
    from svip.commands.train import parse_baselines
    from svip.skills.registry import find_skills

    verdicts: list[Verdict] = []
    try:
        if args.baseline:
            verdicts += check_baselines(parse_baselines(args.baseline), args.out, args.demos)
        elif args.skill:
            verdicts += check_skill(args.skill, args.out, args.demos, args.skills)
        else:
            verdicts += check_baselines(list(BASELINES), None, None)
            for skill in find_skills().names:
                verdicts += check_skill(skill, None, None, None)
    except (FileError, ValueError) as exc:
        print(f"svip train --check: {exc}", flush=True)
        return 1
    for v in verdicts:
        print(v.line())
    counts = {s: sum(v.status == s for v in verdicts) for s in (MATCH, MISMATCH, MISSING, SKIPPED)}
    print(", ".join(f"{n} {s}" for s, n in counts.items() if n) or "nothing to check")
    return 0 if counts[MISMATCH] == 0 and counts[MISSING] == 0 else 1
