"""Locating the gym-aloha MJCF assets without importing the gym_aloha package.

Importing gym_aloha pulls dm_control and gymnasium (which do not work with mujoco 4), so only
the package's folder is looked up.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path


class AssetsNotFoundError(FileNotFoundError):
    """The gym-aloha assets are not installed (pip install --no-deps gym-aloha==0.1.5)."""


def aloha_assets_dir() -> Path:
    """The `assets` folder of the installed gym_aloha package."""
    spec = importlib.util.find_spec("gym_aloha")
    if spec is None or not spec.submodule_search_locations:
        raise AssetsNotFoundError(
            "gym_aloha is not installed: run `pip install --no-deps gym-aloha==0.1.5`"
        )
    folder = Path(next(iter(spec.submodule_search_locations))) / "assets"
    if not folder.is_dir():
        raise AssetsNotFoundError(f"gym_aloha has no assets folder at {folder}")
    return folder


def aloha_mjcf(name: str) -> Path:
    """Path of one MJCF file among the gym-aloha assets, e.g. 'bimanual_viperx_insertion.xml'."""
    path = aloha_assets_dir() / name
    if not path.is_file():
        raise AssetsNotFoundError(f"no MJCF named {name!r} in {path.parent}")
    return path
