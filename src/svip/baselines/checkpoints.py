"""Loading a trained baseline: <folder>/<name>.pt (an svip.learning.checkpoint file) beside its
manifest. A missing checkpoint is an error that names the command that trains it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from torch import nn

from svip.baselines.act import ACTPolicy
from svip.baselines.settings import check_name
from svip.learning.checkpoint import CheckpointError, read_checkpoint
from svip.learning.policy import BimanualPolicy

MANIFEST = "manifest.json"
KINDS = {"dp": BimanualPolicy, "act": ACTPolicy}


def checkpoint_path(folder: str | Path, name: str) -> Path:
    return Path(folder) / f"{check_name(name)}.pt"


def load_baseline(folder: str | Path, name: str) -> tuple[nn.Module, dict[str, Any]]:
    """The model (eval mode) and its manifest, from a `svip train --baseline NAME` folder."""
    path = checkpoint_path(folder, name)
    if not path.is_file():
        raise CheckpointError(
            f"no {name} checkpoint at {path}: train it with `svip train --baseline {name}`"
        )
    hint = f"run `svip train --baseline {name}`"
    try:
        ckpt = read_checkpoint(path)
    except CheckpointError as exc:
        raise CheckpointError(exc.reason, hint) from exc
    cls = KINDS[name]
    if ckpt.kind != cls.kind:
        raise CheckpointError(f"{path}: holds a {ckpt.kind!r} model, not a {name} baseline", hint)
    try:
        model = cls.from_config_dict(ckpt.config)
        model.load_state_dict(ckpt.state_dict)
    except (RuntimeError, ValueError, TypeError, KeyError) as exc:
        raise CheckpointError(f"{path}: weights do not fit the saved config ({exc})") from exc
    if ckpt.manifest.get("baseline") != name:
        raise CheckpointError(f"{path}: its manifest is not that of the {name} baseline")
    return model.eval(), ckpt.manifest
