"""Checkpoints of the learned models: weights (normalization buffers included), the model's
config, and a manifest (command, seed, data hash, metrics, torch version, time).

A checkpoint is one torch file holding a plain dictionary (loadable with weights_only=True),
written atomically (a temporary file in the same folder, then os.replace), with the manifest
also written next to it as JSON (`<name>.manifest.json`) for people and scripts. A missing,
truncated or foreign file gives a CheckpointError that names it.
"""

from __future__ import annotations

import hashlib
import json
import platform
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from svip.files import FileError, write_atomic, write_text_atomic

FORMAT = "svip-learning-checkpoint/1"


class CheckpointError(FileError):
    """A checkpoint is missing, unreadable, or does not hold what was asked for."""


@dataclass(frozen=True)
class Checkpoint:
    path: Path
    kind: str
    config: dict[str, Any]
    state_dict: dict[str, torch.Tensor]
    manifest: dict[str, Any]


def data_hash(*arrays: Any) -> str:
    """SHA-256 over the dtypes, shapes and bytes of numpy arrays / tensors (hex, 16 chars)."""
    h = hashlib.sha256()
    for a in arrays:
        arr = a.detach().cpu().numpy() if isinstance(a, torch.Tensor) else np.asarray(a)
        arr = np.ascontiguousarray(arr)
        h.update(f"{arr.dtype.str}{arr.shape}".encode())
        h.update(arr.tobytes())
    return h.hexdigest()[:16]


def make_manifest(
    command: str, seed: int, data_hash: str, metrics: dict[str, Any] | None = None, **extra: Any
) -> dict[str, Any]:
    """The manifest of a training run; torch/python versions and the time are added."""
    return {
        "command": command,
        "seed": int(seed),
        "data_hash": data_hash,
        "metrics": dict(metrics or {}),
        "torch_version": str(torch.__version__),
        "python_version": platform.python_version(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        **extra,
    }


def manifest_path(path: str | Path) -> Path:
    path = Path(path)
    return path.with_name(path.name + ".manifest.json")


def save_checkpoint(path: str | Path, model: nn.Module, manifest: dict[str, Any]) -> Path:
    """Save a model that has `kind` and `config_dict()` (the svip.learning models)."""
    path = Path(path)
    for attr in ("kind", "config_dict"):
        if not hasattr(model, attr):
            raise TypeError(f"{type(model).__name__} has no {attr!r}; cannot checkpoint it")
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    manifest = {**manifest, "kind": model.kind, "parameters": parameter_count(model)}
    # plain JSON types only, so that the file loads with weights_only=True
    manifest = json.loads(json.dumps(manifest, default=str))
    config = json.loads(json.dumps(model.config_dict()))
    payload = {
        "format": FORMAT,
        "kind": model.kind,
        "config": config,
        "state_dict": state,
        "manifest": manifest,
    }
    write_atomic(path, lambda tmp: torch.save(payload, tmp))
    text = json.dumps(manifest, indent=2, sort_keys=True, default=str) + "\n"
    write_text_atomic(manifest_path(path), text)
    return path


def read_checkpoint(path: str | Path) -> Checkpoint:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for truncated / foreign files
        # torch's first sentence says what it met; the rest is advice on other loaders
        said = " ".join(str(exc).split()).split(". ")[0][:160]
        raise CheckpointError(
            f"{path}: not a readable checkpoint, truncated or not a torch file ({said})"
        ) from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not an svip learning checkpoint (format {FORMAT})")
    for key in ("kind", "config", "state_dict", "manifest"):
        if key not in payload:
            raise CheckpointError(f"{path}: checkpoint lacks '{key}'")
    return Checkpoint(
        path, payload["kind"], payload["config"], payload["state_dict"], payload["manifest"]
    )


def _registry() -> dict[str, type]:
    from svip.learning.generators import QGenerator, TauGenerator
    from svip.learning.policy import BimanualPolicy
    from svip.learning.validator import FeasibilityValidator

    return {
        cls.kind: cls for cls in (QGenerator, TauGenerator, FeasibilityValidator, BimanualPolicy)
    }


def load_model(path: str | Path, kind: str | None = None) -> tuple[nn.Module, dict[str, Any]]:
    """Rebuild a saved model (eval mode) and return it with its manifest; `kind` checks what
    it is ('q_generator', 'tau_generator', 'validator', 'policy')."""
    ckpt = read_checkpoint(path)
    registry = _registry()
    if kind is not None and ckpt.kind != kind:
        raise CheckpointError(f"{ckpt.path}: holds a {ckpt.kind!r} model, expected {kind!r}")
    if ckpt.kind not in registry:
        raise CheckpointError(f"{ckpt.path}: unknown model kind {ckpt.kind!r}")
    try:
        model = registry[ckpt.kind].from_config_dict(ckpt.config)
        model.load_state_dict(ckpt.state_dict)
    except (RuntimeError, ValueError, TypeError, KeyError) as exc:
        raise CheckpointError(f"{ckpt.path}: weights do not fit the saved config ({exc})") from exc
    return model.eval(), ckpt.manifest


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
