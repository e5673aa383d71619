"""`svip render`: a picture of a seeded setup from a chosen camera."""

from __future__ import annotations

import argparse

from svip.cell.env import Cell
from svip.cell.setups import check_setup_name
from svip.cell.tasks import task_registry
from svip.perception.render import render_png
from svip.perception.settings import load_perception_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Draw the simulated cell reset to a seeded setup, as seen from one of its cameras, "
        "into a PNG file, so that a person can look at a setup."
    )
    parser.add_argument(
        "--task",
        default=None,
        choices=task_registry().names,
        help="cell task of config/tasks.yaml (default: the first, the insertion)",
    )
    parser.add_argument(
        "--setup",
        default="id",
        help="a setup of the task (setups.yaml and the task's setups file; default: id); a "
        "setup with a count of objects takes NAME:N (table-to-bin:8)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the setup sampler")
    parser.add_argument("--out", default="scene.png", help="output PNG (default: scene.png)")
    parser.add_argument(
        "--camera",
        default=None,
        help="MJCF camera: top, angle, front_close, left_pillar, right_pillar, left_wrist, "
        "right_wrist (default: the picture camera of config/perception.yaml)",
    )
    parser.add_argument("--width", type=int, default=None, help="pixels (default from config)")
    parser.add_argument("--height", type=int, default=None, help="pixels (default from config)")


def run(args: argparse.Namespace) -> int:
    picture = load_perception_config().picture
    try:
        check_setup_name(args.setup, args.task)
    except ValueError as exc:
        print(f"svip render: {exc}")
        return 2
    cell = Cell(task=args.task)
    placement = cell.reset(args.setup, args.seed)
    try:
        path = render_png(
            cell.model,
            cell.data,
            args.camera or picture.camera,
            args.out,
            args.width or picture.width,
            args.height or picture.height,
        )
    except ValueError as exc:
        print(f"svip render: {exc}")
        return 2
    print(f"{placement}")
    print(f"wrote {path}")
    return 0
