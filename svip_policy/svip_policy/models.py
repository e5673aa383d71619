"""Checkpoint paths of the svip_policy nodes and loading them (no ROS here).

A path given relative is looked up under the node's `models_dir`, itself relative to the
configuration folder (config/) unless absolute. A missing or foreign checkpoint raises a
ValueError (svip.learning.checkpoint.CheckpointError) naming the file, which svip_ros.node.run
turns into a clear error and a non-zero exit.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from svip.config import config_dir
from svip.learning.checkpoint import load_model


def checkpoint_path(models_dir: str, name: str) -> Path:
    """`name` if absolute, else models_dir/name (models_dir relative to config/)."""
    if not name:
        raise ValueError("empty checkpoint file name")
    path = Path(name)
    if path.is_absolute():
        return path
    folder = Path(models_dir)
    if not folder.is_absolute():
        folder = config_dir() / folder
    return folder / path


def load_checkpoint(models_dir: str, name: str, kind: str) -> tuple[nn.Module, Path]:
    """The model of kind `kind` saved at checkpoint_path(models_dir, name), in eval mode."""
    path = checkpoint_path(models_dir, name)
    model, _manifest = load_model(path, kind)
    return model, path


def set_threads(threads: int) -> None:
    if threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    torch.set_num_threads(int(threads))
