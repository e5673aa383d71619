"""`svip train`: the learned models of the bimanual skill from the demonstrations: the
switching-condition generators (q, tau per object), the feasibility validator and the policy;
a checkpoint, a manifest and a loss curve per part, and one manifest for the folder."""

from __future__ import annotations

import argparse
import copy
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from svip.config import load_yaml
from svip.evaluation.workers import add_worker_arguments
from svip.files import write_atomic, write_json_atomic
from svip.learning.checkpoint import data_hash, make_manifest, save_checkpoint
from svip.learning.fitting import (
    Fitted,
    evaluate_validator,
    fit_policy,
    fit_q_generator,
    fit_tau_generator,
    fit_validator,
    learning_config,
    use_configured_threads,
)
from svip.learning.models_manifest import MANIFEST, ManifestError, read_models_manifest
from svip.learning.overrides import RunOverride, apply_overrides
from svip.learning.policy_data import episodes_data_hash
from svip.learning.training import plot_loss_curve, progress_enabled
from svip.skills.registry import SkillFolder, find_skills

PARTS = ("q", "tau", "validator", "policy")


def skill_data_paths(skill: str, cfg: dict[str, Any] | None = None) -> tuple[str, str]:
    """(demonstrations, skill dataset) of a skill: train.yaml's `skill_data` entry for it, else
    train.yaml's `demos` and `dataset` (the default skill's)."""
    cfg = cfg if cfg is not None else load_yaml("train.yaml")
    entry = (cfg.get("skill_data") or {}).get(skill) or {}
    return str(entry.get("demos", cfg["demos"])), str(entry.get("dataset", cfg["dataset"]))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    cfg = load_yaml("train.yaml")
    parser.description = (
        "Train the learned models of a bimanual skill (config/learning.yaml) from the "
        "demonstrations (svip demos) and their skill dataset (svip segment): the q and tau "
        "generators, the feasibility validator and the policy. Writes <part>.pt checkpoints "
        "with manifests, <part>_loss.png and manifest.json into --out."
    )
    parser.add_argument("--quick", action="store_true", help="short runs (tests, smoke checks)")
    parser.add_argument(
        "--skill", default=None, metavar="NAME",
        help=f"the skill to train, a skill folder's name (config/skills/NAME/: "
        f"{', '.join(find_skills().names)}; default train.yaml's skill: {cfg['skill']}); "
        "its skill.yaml says which "
        "objects get a trajectory generator and who holds them, train.yaml's skill_data "
        "where its demonstrations and dataset are",
    )  # fmt: skip
    parser.add_argument(
        "--out", default=None,
        help="(config/skills/SKILL/models/: the skill folder's; with --baseline the "
        "folder of <name>/ folders, baselines.yaml's out)",
    )  # fmt: skip
    parser.add_argument(
        "--parts", default=",".join(PARTS), help=f"comma-separated subset of {','.join(PARTS)}"
    )
    parser.add_argument(
        "--demos", default=None,
        help=f"episode bags (the skill's in train.yaml's skill_data, else {cfg['demos']})",
    )  # fmt: skip
    parser.add_argument(
        "--skills", default=None,
        help=f"skill dataset folder (the skill's in train.yaml's skill_data, else "
        f"{cfg['dataset']})",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="seed of every training run (0)")
    parser.add_argument(
        "--head", default=None, help="policy head (diffusion, regression; train.yaml's default)"
    )
    parser.add_argument(
        "--max-steps", type=int, default=None, help="cap every part's training steps (smoke tests)"
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
        help="change a value of a learning.yaml section's training run for this training "
        "(e.g. policy.lr=3e-4, q_generator.steps=500); repeatable",
    )  # fmt: skip
    sweep = parser.add_argument_group("sweeps")
    sweep.add_argument(
        "--sweep", action="append", default=[], metavar="NAME=V1,V2",
        help="train once per combination of the values, each run a Ray task into "
        "--out/NAME-V[_NAME-V]/ with its manifest and train.log, and --out/sweep.json over "
        "them; NAME: seed, head, max-steps or a --set key (SECTION.KEY); repeatable",
    )  # fmt: skip
    add_worker_arguments(
        sweep, "a sweep's runs",
        workers_help="runs of a sweep at once, one CPU each (1); a private local Ray unless "
        "--address",
        address_help="the Ray cluster to run a sweep on (HOST:6379, as `ray start --head` "
        "prints it); it needs N CPUs, this checkout and the data at the same paths on every node",
    )  # fmt: skip
    parser.add_argument(
        "--baseline", default=None, metavar="NAME[,NAME]",
        help="train end-to-end baselines instead (dp: Diffusion Policy, act: ACT; "
        "config/baselines.yaml) on the whole demonstration episodes",
    )  # fmt: skip
    parser.add_argument(
        "--check", action="store_true",
        help="train nothing: rebuild the data each shipped checkpoint's manifest hashes (both "
        "baselines, every skill's models; with --baseline or --skill those, from --out, "
        "--demos, --skills) from today's demonstrations and print per checkpoint match or "
        "mismatch, both hashes and the command that retrains it; exit 1 on a mismatch or "
        "missing data",
    )  # fmt: skip


def parse_parts(text: str) -> list[str]:
    parts = [p.strip() for p in text.split(",") if p.strip()]
    unknown = sorted(set(parts) - set(PARTS))
    if unknown or not parts:
        raise ValueError(f"--parts: unknown {unknown or 'empty'}; choose from {','.join(PARTS)}")
    return [p for p in PARTS if p in parts]


def seeded(section: dict[str, Any], seed: int, max_steps: int | None = None) -> dict[str, Any]:
    """A copy of a learning.yaml section with every training run's seed set (and its steps
    capped at max_steps)."""
    out = copy.deepcopy(section)
    for run in out["train"].values():
        run["seed"] = int(seed)
        if max_steps is not None:
            if max_steps < 1:
                raise ValueError(f"--max-steps must be >= 1, got {max_steps}")
            run["steps"] = min(int(run["steps"]), max_steps)
            run["warmup"] = min(int(run.get("warmup", 0)), max(1, max_steps // 5))
    return out


class Trainer:
    """Trains the parts of one skill (`train_<part>`) into args.out and writes its manifest;
    `folder` (the skill folder) says which objects get a trajectory generator and the order of
    the policy's clouds."""

    def __init__(self, args: argparse.Namespace, folder: SkillFolder) -> None:
        from svip.scene_graph.dataset import SkillDataset

        self.args = args
        self.out = Path(args.out)
        self.settings = load_yaml("train.yaml")
        self.learning = learning_config()
        self.folder = folder
        self.skill = folder.name
        self.dataset = SkillDataset.read(args.skills)
        # a sweep's run names the command that trains its folder alone
        self.command = getattr(args, "command", None) or shlex.join(
            ["svip", "train", *(sys.argv[2:] if _from_cli() else [])]
        )
        self.overrides = tuple(RunOverride.parse(t, self.learning) for t in args.set or ())
        self.records: dict[str, dict[str, Any]] = {}
        self.kept = self.previous_parts()
        self.started = time.perf_counter()
        self._episodes = None

    def previous_parts(self) -> dict[str, dict[str, Any]]:
        """The parts already in --out (kept where not trained again), read before any training
        so that a manifest that cannot be read stops the run before it replaces a file."""
        if not (self.out / MANIFEST).is_file():
            return {}
        try:
            return read_models_manifest(self.out, self.skill)["parts"]
        except ManifestError as exc:
            hint = f"move it away and run `svip train --skill {self.skill}` (every part)"
            raise ManifestError(exc.reason, hint) from exc

    def section(self, name: str) -> dict[str, Any]:
        section = seeded(self.learning[name], self.args.seed, self.args.max_steps)
        return apply_overrides(section, name, self.overrides)

    def episodes(self):
        from svip.learning.skill_data import read_skill_episodes, skill_samples

        if self._episodes is None:
            samples = skill_samples(self.dataset, self.skill)
            self._episodes = (samples, read_skill_episodes(self.args.demos, samples))
        return self._episodes

    def save(self, name: str, fitted: Fitted, digest: str, metrics: dict[str, Any]) -> None:
        metrics = {
            "final_loss": fitted.result.final_loss,
            "train_seconds": round(fitted.result.seconds, 2),
            "steps": len(fitted.result.losses),
            **metrics,
        }
        manifest = make_manifest(
            self.command, self.args.seed, digest, metrics,
            skill=self.skill, part=name, quick=bool(self.args.quick),
        )  # fmt: skip
        path = save_checkpoint(self.out / f"{name}.pt", fitted.model, manifest)
        plot_loss_curve(fitted.result.losses, self.out / f"{name}_loss.png", f"{name} loss")
        self.records[name] = {"checkpoint": path.name, "data_hash": digest, "metrics": metrics}
        # the manifest follows each checkpoint, so that a later part's failure leaves a folder
        # whose manifest says what each file holds
        self.write_manifest(time.perf_counter() - self.started)
        print(f"{name}: final loss {metrics['final_loss']:.4g} in {metrics['train_seconds']} s")

    # -- the parts ----------------------------------------------------------------------------
    # -- the parts' data (also what `svip train --check` hashes) --------------------------------
    def q_examples(self) -> np.ndarray:
        from svip.learning.skill_data import q_data

        return q_data(self.dataset, self.skill)

    def tau_examples(self, obj: str, seed: int):
        """The trajectory data of `obj` and its (train, held-out) split under run seed `seed`."""
        from svip.learning.skill_data import tau_data

        section = self.section("tau_generator")
        evaluation = section["evaluation"]
        d = tau_data(self.dataset, obj, int(section["model"]["horizon"]))
        train, held_out = held_out_split(
            len(d.clouds), float(evaluation["held_out_fraction"]), int(evaluation["seed"]) + seed
        )
        return d, train, held_out

    def policy_examples(self) -> list:
        """The policy's episodes: the skill segments' clouds re-perceived from the recorded
        frames (train.yaml policy_data), each demonstration's resampling seeded by its seed."""
        from svip.learning.skill_data import policy_episodes

        samples, episodes = self.episodes()
        pdata = self.settings["policy_data"]
        bar = tqdm(
            list(zip(samples, episodes, strict=True)), desc="policy data",
            disable=not progress_enabled(),
        )  # fmt: skip
        data = []
        for b, e in bar:
            data += policy_episodes(
                [b], [e], list(self.folder.policy_objects), int(pdata["stored_points"]),
                int(pdata["seed"]) + e.meta.seed,
            )  # fmt: skip
        return data

    def data_digest(self, part: str, seed: int) -> str | None:
        """The data hash training `part` with run seed `seed` would record for today's data;
        None for the validator (its data set is built by collision checks of sampled starts,
        minutes of work: not recomputed)."""
        if part == "q_generator":
            return data_hash(self.q_examples())
        if part.startswith("tau_"):
            d, train, _ = self.tau_examples(part.removeprefix("tau_"), seed)
            return tau_digest(d, train)
        if part == "policy":
            return episodes_data_hash(self.policy_examples())
        return None

    # -- the parts ----------------------------------------------------------------------------
    def train_q(self) -> None:
        q = self.q_examples()
        fitted = fit_q_generator(q, self.section("q_generator"), self.args.quick)
        self.save("q_generator", fitted, data_hash(q), {"examples": len(q)})

    def train_tau(self) -> None:
        section = self.section("tau_generator")
        evaluation = section["evaluation"]
        for obj in self.folder.tau_objects:
            print(f"tau_{obj}: training the trajectory generator", flush=True)
            d, train, held_out = self.tau_examples(obj, self.args.seed)
            fitted = fit_tau_generator(
                d.clouds[train], d.positions[train], d.rotations[train], section, self.args.quick
            )
            grasp = self.grasp_accuracy(fitted, d, train, held_out, evaluation, obj)
            digest = tau_digest(d, train)
            metrics = {
                "examples": len(train),
                "held_out_examples": len(held_out),
                "object": obj,
                "grasp": grasp,
            }
            self.save(f"tau_{obj}", fitted, digest, metrics)

    def grasp_accuracy(self, fitted, d, train, held_out, evaluation, obj: str) -> dict[str, Any]:
        """Final-grasp errors (svip.learning.grasp_accuracy) on the held-out picks and on as
        many training picks (all of them when none is held out), each sample in its best form
        under the object's yaw symmetry (config/objects.yaml: a box's half turn, a cube's
        quarter turns)."""
        from svip.cell.objects import object_registry
        from svip.learning.grasp_accuracy import evaluate_grasps

        spec = object_registry()[obj]
        shape = spec.shape
        reach = (
            max(shape.radius, shape.half_height) if spec.is_cylinder else max(shape.half_extents)
        )
        samples = int(evaluation["samples"]["quick" if self.args.quick else "full"])
        seed = int(evaluation["seed"]) + self.args.seed
        sets = {"held_out": held_out, "train": train[: len(held_out) or len(train)]}
        out = {}
        for name, idx in sets.items():
            if len(idx):
                out[name] = evaluate_grasps(
                    fitted.model, d.clouds[idx], d.positions[idx, -1], d.rotations[idx, -1],
                    samples, seed, spec.yaw_symmetry, reach,
                )  # fmt: skip
                s = out[name]
                turns = f"modulo 360/{spec.yaw_symmetry} deg" if spec.yaw_symmetry else "any turn"
                print(
                    f"{name} grasps ({s['examples']} picks x {samples} samples, symmetry-aware, "
                    f"yaw {turns}): "
                    f"position mean {s['position_mm_mean']:.1f} mm median "
                    f"{s['position_mm_median']:.1f} mm, rotation mean {s['rotation_deg_mean']:.1f} "
                    f"deg median {s['rotation_deg_median']:.1f} deg"
                )
        return out

    def train_validator(self) -> None:
        from svip.cell.scene import build_model
        from svip.collision import CollisionWorld
        from svip.learning.skill_data import skill_trajectories
        from svip.learning.validator_dataset import (
            ObstacleSampler,
            ObstacleSamplerConfig,
            build_validator_dataset,
            moved_trajectories,
        )

        section = self.section("validator")
        ds_cfg = section["dataset"]
        mode = "quick" if self.args.quick else "full"
        seed = int(ds_cfg["seed"]) + self.args.seed
        samples, episodes = self.episodes()
        demonstrated = skill_trajectories(samples, episodes, self.folder.holders)
        starts = self.validator_starts(demonstrated, int(ds_cfg["sampled_starts"][mode]), seed)
        trajectories = moved_trajectories(starts, demonstrated)
        per = int(ds_cfg["obstacles_per_start"][mode])
        sampler = ObstacleSampler(ObstacleSamplerConfig.from_dict(section["obstacles"]))
        data = build_validator_dataset(
            CollisionWorld(build_model()), trajectories, sampler, per,
            stride=int(ds_cfg["stride"]), seed=seed,
        )  # fmt: skip
        train, held_out = data.split_by_trajectory(float(ds_cfg["held_out_fraction"]), seed)
        fitted = fit_validator(train, section, self.args.quick)
        margin = float(load_yaml("planner.yaml")["streams"]["safety_margin_m"])
        scores = evaluate_validator(fitted.model, held_out, margin)
        print(
            f"validator held-out ({scores['cases']} cases, {len(set(held_out.trajectory))} "
            f"starts): MAE {scores['mae'] * 1000:.1f} mm (constant "
            f"{scores['mae_constant'] * 1000:.1f} mm); at the planner's margin {margin} m: "
            f"unsafe precision {scores['precision_unsafe']:.3f} recall "
            f"{scores['recall_unsafe']:.3f}, safe precision {scores['precision_safe']:.3f} "
            f"recall {scores['recall_safe']:.3f}, accuracy {scores['accuracy']:.3f} (unsafe "
            f"fraction {scores['unsafe_fraction']:.3f})"
        )
        digest = data_hash(data.q, data.positions, data.features, data.delta)
        cases = self.save_validator_cases(held_out, margin, int(ds_cfg["saved_cases"]), seed)
        metrics = {
            "held_out": scores,
            "held_out_cases_file": cases.name,
            "margin": margin,
            "rows": len(data),
            "starts": len(trajectories),
            "demonstrations": len(demonstrated),
            "dataset_seconds": round(data.build_seconds, 2),
        }
        self.save("validator", fitted, digest, metrics)

    def save_validator_cases(self, held_out, margin: float, n: int, seed: int) -> Path:
        """A few held-out labelled cases beside the checkpoint (n / 2 each side of the margin,
        drawn at random), so that a checkout without the data can check the checkpoint's
        verdicts (test/test_validator.py)."""
        rng = np.random.default_rng(seed)
        unsafe = np.flatnonzero(held_out.delta <= margin)
        safe = np.flatnonzero(held_out.delta > margin)
        rows = np.concatenate([
            rng.choice(side, size=min(len(side), n // 2), replace=False) for side in (unsafe, safe)
        ])  # fmt: skip
        arrays = {
            "q": held_out.q[rows], "positions": held_out.positions[rows],
            "features": held_out.features[rows], "delta": held_out.delta[rows],
            "margin": np.array(margin),
        }  # fmt: skip
        return write_atomic(
            self.out / "validator_held_out.npz", lambda tmp: np.savez(tmp, **arrays)
        )

    def validator_starts(self, demonstrated, n: int, seed: int) -> np.ndarray:
        """The skill starts of the validator's data set, as the planner samples them: n
        samples of q_pre from the q generator in --out (trained in this run or before), and
        the demonstrations' own starts."""
        from svip.action_layout import ARM_JOINT_INDICES
        from svip.learning.checkpoint import load_model

        path = self.out / "q_generator.pt"
        if not path.is_file():
            raise FileNotFoundError(f"{path}: the validator's starts come from the q generator "
                                    "(svip train --parts q,validator)")  # fmt: skip
        q_model = load_model(path, "q_generator")[0]
        sampled = q_model.sample(n, torch.Generator().manual_seed(seed)).double().numpy()[:, :12]
        own = np.stack([t.q[0, ARM_JOINT_INDICES] for t in demonstrated])
        return np.concatenate([own, sampled])

    def train_policy(self) -> None:
        section = self.section("policy")
        # the skill's own augmentation (skill.yaml policy_augment) over learning.yaml's
        section["augment"] = {**(section.get("augment") or {}), **self.folder.policy_augment}
        objects = list(self.folder.policy_objects)
        samples, _ = self.episodes()
        started = time.perf_counter()
        data = self.policy_examples()
        prep = time.perf_counter() - started
        head = self.args.head or self.settings.get("policy", {}).get("head")
        fitted = fit_policy(data, section, self.args.quick, head=head)
        digest = episodes_data_hash(data)
        metrics = {
            "episodes": len(data),
            "windows": int(sum(len(ep) for ep in data)),
            "objects": objects,
            "head": fitted.model.config.head,
            "data_seconds": round(prep, 2),
            "segment_start_mean": float(np.mean([b.t_pre[0] for b in samples])),
        }
        self.save("policy", fitted, digest, metrics)

    # -- the folder manifest ------------------------------------------------------------------
    def write_manifest(self, seconds: float) -> Path:
        path = self.out / MANIFEST
        parts = {**self.kept, **self.records}  # the parts not retrained this time are kept
        manifest = make_manifest(
            self.command, self.args.seed, combined_hash(p["data_hash"] for p in parts.values()),
            {k: v["metrics"] for k, v in parts.items()},
            skill=self.skill, parts=parts,
            quick=bool(self.args.quick),
            seconds=round(seconds, 1), threads=torch.get_num_threads(),
        )  # fmt: skip
        return write_json_atomic(path, manifest, indent=2, sort_keys=True, default=str)


def held_out_split(n: int, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices (train, held out) of n examples: round(fraction * n) held out at random (none
    when that rounds to 0), the rest for training."""
    if not 0 <= fraction < 1:
        raise ValueError(f"held_out_fraction must be in [0, 1), got {fraction}")
    order = np.random.default_rng(seed).permutation(n)
    n_out = round(fraction * n)
    return np.sort(order[n_out:]), np.sort(order[:n_out])


def tau_digest(d, train: np.ndarray) -> str:
    """The data hash of a trajectory generator's training examples."""
    return data_hash(d.clouds[train], d.positions[train], d.rotations[train])


def combined_hash(hashes) -> str:
    """One data hash for the folder: over the parts' hashes (sorted)."""
    joined = "".join(sorted(hashes)).encode()
    return data_hash(np.frombuffer(joined, dtype=np.uint8))


def _from_cli() -> bool:
    return len(sys.argv) > 1 and sys.argv[1] == "train"


def parse_baselines(text: str) -> list[str]:
    from svip.baselines import BASELINES

    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = sorted(set(names) - set(BASELINES))
    if unknown or not names:
        raise ValueError(
            f"--baseline: unknown {unknown or 'empty'}; choose from {','.join(BASELINES)}"
        )
    return [n for n in BASELINES if n in names]


def baseline_validation(name: str, objects, settings, quick: bool):
    """The validation rollouts of baselines.yaml's validation.full or .quick (None when its
    `every` is 0), with the agent, perception profile and referee of `svip eval --agent NAME`."""
    from svip.baselines.validation import RolloutValidation, ValidationSettings
    from svip.commands.eval_svip import referee_settings
    from svip.perception.settings import load_perception_config

    run = "quick" if quick else "full"
    v = ValidationSettings.from_dict(settings.validation[run], f"baselines.yaml: validation.{run}")
    if not v.active:
        return None
    referee = referee_settings(argparse.Namespace(task=None, episode_limit=None))
    profile = load_perception_config().profile(v.perception)
    log = lambda line: print(line, flush=True)  # noqa: E731
    return RolloutValidation(name, tuple(objects), settings, referee, v, profile, log=log)


def run_baselines(args: argparse.Namespace) -> int:
    """svip train --baseline NAME[,NAME]: one data read, one training run and folder each."""
    from svip.baselines.episodes import read_whole_episodes
    from svip.baselines.settings import BaselineSettings
    from svip.baselines.training import fit_baseline, save_baseline

    try:
        names = parse_baselines(args.baseline)
    except ValueError as exc:
        print(f"svip train: {exc}", file=sys.stderr)
        return 2
    threads = use_configured_threads()
    started = time.perf_counter()
    try:
        settings = BaselineSettings.load()
        demos = args.demos or settings.demos
        bar = (lambda it: tqdm(it, desc="episodes")) if progress_enabled() else None
        whole = read_whole_episodes(
            demos, settings.objects, settings.stored_points,
            settings.data_seed + args.seed, settings.start_step, progress=bar,
        )  # fmt: skip
        data_seconds = time.perf_counter() - started
        print(
            f"whole episodes: {len(whole)} from {demos}, {whole.steps} steps, "
            f"in {data_seconds:.0f} s"
        )
        command = shlex.join(["svip", "train", *(sys.argv[2:] if _from_cli() else [])])
        for name in names:
            section = seeded(settings.section(name), args.seed, args.max_steps)
            validation = baseline_validation(name, whole.objects, settings, args.quick)
            fitted = fit_baseline(name, whole, section, args.quick, validation=validation)
            folder = settings.folder(name, args.out)
            path = save_baseline(
                name, fitted, whole, folder, command=command, seed=args.seed,
                quick=args.quick, section=section, demos=str(demos), data_seconds=data_seconds,
                validation=validation,
            )  # fmt: skip
            r = fitted.result
            print(
                f"{name}: loss {r.losses[0]:.4g} -> {r.final_loss:.4g} in {len(r.losses)} steps, "
                f"{r.seconds:.0f} s on {threads} thread(s); {path} "
                f"({path.stat().st_size / 1e6:.1f} MB)"
            )
    except (ValueError, FileNotFoundError) as exc:
        print(f"svip train: {exc}", file=sys.stderr)
        return 1
    print(f"trained {', '.join(names)} in {time.perf_counter() - started:.0f} s")
    return 0


def resolve(args: argparse.Namespace) -> tuple[SkillFolder, list[str]]:
    """The skill folder and parts of the options; --out, --demos and --skills filled in from
    the skill folder and train.yaml where not given."""
    cfg = load_yaml("train.yaml")
    # --skill, else train.yaml's; an unknown name is an error listing the skill folders
    folder = find_skills().get(str(getattr(args, "skill", None) or cfg["skill"]))
    parts = parse_parts(args.parts)
    demos, dataset = skill_data_paths(folder.name, cfg)
    args.out = args.out or str(folder.models_dir)
    args.demos = args.demos or demos
    args.skills = args.skills or dataset
    return folder, parts


def run(args: argparse.Namespace) -> int:
    if getattr(args, "check", False):
        from svip.commands.train_check import run_check

        return run_check(args)
    if getattr(args, "baseline", None):
        if getattr(args, "set", None) or getattr(args, "sweep", None):
            print("svip train: --set and --sweep change SViP's parts, not --baseline's",
                  file=sys.stderr)  # fmt: skip
            return 2
        return run_baselines(args)
    if getattr(args, "sweep", None):
        from svip.commands.train_sweep import run_sweep_command

        return run_sweep_command(args)
    try:
        folder, parts = resolve(args)
        for text in args.set:  # checked before any training (the Trainer applies them)
            RunOverride.parse(text, learning_config())
    except ValueError as exc:
        print(f"svip train: {exc}", file=sys.stderr)
        return 2
    print(f"svip train: skill '{folder.name}' from {args.demos} and {args.skills} -> {args.out}")
    use_configured_threads()
    started = time.perf_counter()
    try:
        trainer = Trainer(args, folder)
        for part in parts:
            getattr(trainer, f"train_{part}")()
    except (ValueError, FileNotFoundError) as exc:
        print(f"svip train: {exc}", file=sys.stderr)
        return 1
    path = trainer.write_manifest(time.perf_counter() - started)
    print(f"trained {', '.join(parts)} in {time.perf_counter() - started:.0f} s -> {path}")
    return 0
