"""`svip graph`: a picture of one demonstration's event-driven scene graph sequence G(D)."""

from __future__ import annotations

import argparse
from pathlib import Path

from svip.bags import BagError, read_episode
from svip.scene_graph.draw import draw_sequence
from svip.scene_graph.episodes import observations_from_episode
from svip.scene_graph.sequence import SegmentationError, build_sequence, segment
from svip.scene_graph.settings import load_scene_graph_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Draw the event-driven scene graph sequence of one demonstration (a rosbag2 episode "
        "folder, or a bare .mcap file) into a PNG: one panel per contact-mode change, "
        "grippers, objects and regions as nodes, edges labelled with their predicate and "
        "continuous variable (q, g, p), the edges that changed, and the operations of its "
        "segmentation (G_pre / G_mid / G_eff)."
    )
    parser.add_argument("bag", help="episode bag: a rosbag2 folder or a bare .mcap file")
    parser.add_argument("--out", default=None, help="PNG file (default: <bag name>_graphs.png)")
    parser.add_argument("--columns", type=int, default=4, help="panels per row (4)")


def run(args: argparse.Namespace) -> int:
    bag = Path(args.bag)
    name = bag.stem if bag.is_file() else bag.name  # a bare file's name without '.mcap'
    out = Path(args.out) if args.out else Path(f"{name}_graphs.png")
    if out.suffix.lower() != ".png":
        print(f"svip graph: --out must name a .png file, got {out}")
        return 2
    if args.columns < 1:
        print(f"svip graph: --columns must be >= 1, got {args.columns}")
        return 2
    config = load_scene_graph_config()
    try:
        episode = read_episode(bag)
        observations = observations_from_episode(episode)
        sequence = build_sequence(observations)
    except (BagError, SegmentationError, ValueError) as exc:
        print(f"svip graph: {exc}")
        return 2
    try:
        segmentation = segment(sequence, observations, config)
        skeleton = " ".join(segmentation.skeleton())
    except (SegmentationError, ValueError) as exc:
        segmentation, skeleton = None, f"not segmented ({exc})"
    title = (
        f"{name} ({episode.meta.setup or 'setup unknown'}, seed {episode.meta.seed}): "
        f"{len(sequence.events)} scene graphs; skeleton: {skeleton}"
    )
    print(sequence.describe())
    print(f"skeleton: {skeleton}")
    path = draw_sequence(sequence, out, args.columns, segmentation, title)
    print(f"wrote {path}")
    return 0
