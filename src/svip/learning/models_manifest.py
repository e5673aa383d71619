"""The manifest of a skill's models folder (`svip train` writes it, `manifest.json`): which part
(q_generator, tau_<object>, validator, policy) is in which checkpoint, with each part's data hash
and metrics, and the skill the models are of. Read here only, so that a missing, truncated or
foreign manifest is one CheckpointError naming the file and the command that writes it anew."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from svip.files import FileError, read_json

MANIFEST = "manifest.json"


class ManifestError(FileError):
    """A models folder's manifest is missing or does not say what it must."""


def train_hint(skill: str | None, folder: str | Path | None = None) -> str:
    """The command that writes a skill's models (and their manifest) anew."""
    command = "svip train" + (f" --skill {skill}" if skill else "")
    return f"run `{command}{f' --out {folder}' if folder else ''}`"


def read_models_manifest(folder: str | Path, skill: str | None = None) -> dict[str, Any]:
    """The manifest of the models in `folder`; given `skill`, they must be that skill's. Each
    part's record has its checkpoint file name and its metrics."""
    path = Path(folder) / MANIFEST
    hint = train_hint(skill)
    try:
        manifest = read_json(path, "a models manifest (svip train's)")
    except FileError as exc:
        raise ManifestError(exc.reason, hint) from exc
    if not isinstance(manifest, dict) or not isinstance(manifest.get("parts"), dict):
        raise ManifestError(f"{path}: not a models manifest (no 'parts' mapping)", hint)
    if skill is not None and manifest.get("skill") != skill:
        raise ManifestError(
            f"{path}: the models are of skill {manifest.get('skill')!r}, not {skill!r}", hint
        )
    for name, record in manifest["parts"].items():
        if not (
            isinstance(record, dict)
            and isinstance(record.get("checkpoint"), str)
            and isinstance(record.get("metrics"), dict)
        ):
            raise ManifestError(
                f"{path}: part {name!r} lacks its 'checkpoint' file name or 'metrics'", hint
            )
    return manifest
