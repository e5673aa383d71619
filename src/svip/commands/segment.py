"""`svip segment`: scene graph sequences and skeletons of demonstrations, the PDDL domain and
streams of their skills, and the dataset of decision variables the learners train on."""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path

from svip.bags import BagError, read_episode, read_index
from svip.bags.index import DatasetIndexError
from svip.files import write_json_atomic
from svip.planning.skill_grasps import write_skill_grasps
from svip.scene_graph.dataset import SkillDataset
from svip.scene_graph.decision_variables import decision_variables
from svip.scene_graph.episodes import observations_from_episode
from svip.scene_graph.sequence import SegmentationError, build_sequence, segment
from svip.scene_graph.settings import load_scene_graph_config
from svip.skills.effects import (
    EFFECT_NAME,
    effect_sample,
    effects_from_samples,
    load_effect_settings,
    save_effects,
)
from svip.skills.operators import build_domain, start_grasp_roles
from svip.skills.pddl import write_domain_files
from svip.skills.skill import collect_skills


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Segment demonstrations (rosbag2 episode folders or bare .mcap files, or dataset "
        "folders with an index.json) into event-driven scene graph sequences and operation "
        "skeletons; print them; write the skills' PDDL domain and streams (domain.pddl, "
        "stream.pddl) and the dataset of decision variables (skill_dataset.npz/.json) and each "
        "bimanual skill's observable effect (effect.json) into --out."
    )
    parser.add_argument(
        "bags", nargs="+", help="episode bags (rosbag2 folders, .mcap files) or dataset folders"
    )
    parser.add_argument("--out", default=None, help="folder for the PDDL files and the dataset")
    parser.add_argument("--json", default=None, help="JSON file: per bag, its skeleton")
    parser.add_argument("--quiet", action="store_true", help="print only the skeletons")


def expand(paths: list[str]) -> list[Path]:
    """Bags named directly, and every bag of a dataset folder (from its index)."""
    out: list[Path] = []
    for raw in paths:
        path = Path(raw)
        if (path / "index.json").is_file():
            try:
                out += [path / e.file for e in read_index(path)]
            except DatasetIndexError as exc:
                raise BagError(str(exc)) from exc
        else:
            out.append(path)
    return out


def with_task_names(config, episode):
    """The scene-graph settings with the bimanual skill named as the episode's task declares
    it (config/tasks.yaml `skill`, the bag's metadata `task` as `svip demos` records it): a
    handoff demonstration's BiOperation is `handoff`, not the first of scene_graph.yaml's
    bimanual_names. A bag without a task, or of an undeclared one, keeps those names."""
    from svip.cell.tasks import task_registry

    task = episode.meta.extra.get("task")
    registry = task_registry()
    if not task or task not in registry.names:
        return config
    names = (registry[task].skill,)
    if config.segmentation.bimanual_names[:1] == names:
        return config
    segmentation = replace(config.segmentation, bimanual_names=names)
    return replace(config, segmentation=segmentation)


def describe_effect(effect) -> str:
    """One line: the effect's contact change and relative pose with its tolerance (or, for a
    one-object skill, its grasp change)."""
    if hasattr(effect, "describe"):
        return effect.describe()
    names = ("along", "across", "up")
    lo = [v - t for v, t in zip(effect.expected, effect.below, strict=True)]
    hi = [v + t for v, t in zip(effect.expected, effect.above, strict=True)]
    parts = [f"{n} {a:.4f} .. {b:.4f} m" for n, a, b in zip(names, lo, hi, strict=False)]
    parts.append(f"yaw {math.degrees(lo[3]):.2f} .. {math.degrees(hi[3]):.2f} deg")
    added = " ".join(f"+Contact({a}, {b})" for a, b in effect.contact_added)
    removed = " ".join(f"-Contact({a}, {b})" for a, b in effect.contact_removed)
    change = " ".join(x for x in (added, removed) if x) or "no contact change"
    return (
        f"effect of {effect.skill}: {change}; {effect.child} in {effect.frame}'s frame: "
        f"{', '.join(parts)} ({effect.demonstrations} demonstrations, {effect.frames} frames)"
    )


def run(args: argparse.Namespace) -> int:
    config = load_scene_graph_config()
    effect_settings = load_effect_settings()
    try:
        bags = expand(args.bags)
    except BagError as exc:
        print(f"svip segment: {exc}")
        return 2
    segmentations, skeletons, failed = {}, {}, []
    dataset = SkillDataset()
    effect_samples = []
    for bag in bags:
        name = bag.name if bag.name not in segmentations else str(bag)
        try:
            episode = read_episode(bag)
            observations = observations_from_episode(episode)
            sequence = build_sequence(observations)
            segmentation = segment(sequence, observations, with_task_names(config, episode))
            picks, bimanual = decision_variables(name, sequence, segmentation, observations, config)
            samples = [
                effect_sample(
                    name, seg, sequence, observations, effect_settings, config.grasp.open_off
                )
                for seg in segmentation.bimanual
            ]
        except (BagError, SegmentationError, ValueError) as exc:
            text = str(exc)
            print(text if str(bag) in text else f"{bag}: {text}")
            failed.append(str(bag))
            continue
        segmentations[name] = segmentation
        skeletons[str(bag)] = segmentation.names()
        dataset.add(name, segmentation.names(), picks, bimanual)
        effect_samples += samples
        if not args.quiet:
            print(f"== {bag} ({len(sequence.events)} scene graphs)")
            print(sequence.describe())
        print(
            f"{name}: {len(segmentation.operations)} operations: "
            f"{' '.join(segmentation.skeleton())}"
        )
    distinct = {tuple(s) for s in skeletons.values()}
    print(
        f"{len(skeletons)} demonstrations segmented, {len(failed)} failed; "
        f"{len(distinct)} distinct skeleton(s)"
    )
    for skel in distinct:
        count = sum(1 for s in skeletons.values() if tuple(s) == skel)
        print(f"  {count} x {' '.join(skel)} ({len(skel)} operations)")
    if args.json:
        write_json_atomic(Path(args.json), {"skeletons": skeletons, "failed": failed})
    if args.out and segmentations:
        out = Path(args.out)
        try:
            model = build_domain(collect_skills(segmentations), config.operators)
        except ValueError as exc:
            print(f"svip segment: the demonstrations disagree on their skills: {exc}")
            return 1
        try:
            effects = effects_from_samples(
                effect_samples, effect_settings, config.contact.distance_off_m
            )
        except ValueError as exc:
            print(f"svip segment: the demonstrations disagree on their skills' effects: {exc}")
            return 1
        domain, streams = write_domain_files(model, out)
        data = dataset.write(out)
        grasps = write_skill_grasps(out, dataset, start_grasp_roles(model))
        effect = save_effects(out / EFFECT_NAME, effects)
        print(f"wrote {domain}, {streams}, {grasps}, {effect} and {data}")
        for e in effects:
            print(describe_effect(e))
    return 1 if failed else 0
