"""Semantic labels from MuJoCo segmentation renders.

MuJoCo's segmentation render gives, per pixel, (object id, object type); for geoms the type is
mjOBJ_GEOM and the id is the geom id. Each geom is given a semantic label by matching its name,
or its body's name, against glob patterns: first the objects' (config/objects.yaml, in
declaration order), then the cell parts' (`labels:` of config/perception.yaml).

A label is an integer: the cell parts are the fixed `Label` enum (0-4); each object's is its
declared `label` (svip.cell.objects), looked up with `registry.label_of(name)`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from fnmatch import fnmatchcase
from typing import Any

import mujoco
import numpy as np

from svip.cell.objects import ObjectRegistry


class Label(IntEnum):
    """Per-pixel / per-point semantic label of the cell parts. The integer is what images and
    clouds store; objects have theirs from config/objects.yaml (5 and up)."""

    BACKGROUND = 0
    TABLE = 1
    ROBOT = 2
    GRIPPER_LEFT = 3
    GRIPPER_RIGHT = 4

    @property
    def key(self) -> str:
        """The lower-case name used in configuration and in result dictionaries."""
        return self.name.lower()

    @classmethod
    def from_key(cls, key: str) -> Label:
        """The label named `key` (e.g. 'gripper_left'); a ValueError lists the known names."""
        try:
            return cls[key.upper()]
        except KeyError:
            known = ", ".join(label.key for label in cls)
            raise ValueError(f"unknown label '{key}' (cell parts: {known})") from None


def label_names(objects: ObjectRegistry) -> dict[int, str]:
    """Label integer -> name, of the cell parts and the declared objects."""
    return {
        **{int(label): label.key for label in Label},
        **{s.label: n for n, s in objects.items()},
    }


def label_value(key: str, objects: ObjectRegistry) -> int:
    """The label integer of a cell part or a declared object; a ValueError lists both."""
    if key in objects:
        return objects.label_of(key)
    try:
        return int(Label.from_key(key))
    except ValueError:
        known = ", ".join(label_names(objects).values())
        raise ValueError(f"unknown label '{key}' (known: {known})") from None


@dataclass(frozen=True)
class LabelRule:
    """Geom-name and body-name glob patterns that give a geom one label."""

    label: int
    geom_patterns: tuple[str, ...]
    body_patterns: tuple[str, ...]

    def matches(self, geom_name: str, body_name: str) -> bool:
        by_geom = bool(geom_name) and any(fnmatchcase(geom_name, p) for p in self.geom_patterns)
        by_body = bool(body_name) and any(fnmatchcase(body_name, p) for p in self.body_patterns)
        return by_geom or by_body


@dataclass(frozen=True)
class LabelPatterns:
    """Ordered label rules: the first rule that matches a geom gives its label."""

    rules: tuple[LabelRule, ...]

    @classmethod
    def from_mapping(cls, mapping: dict[str, Any], objects: ObjectRegistry) -> LabelPatterns:
        """The objects' patterns (in declaration order), then the cell parts' from the `labels:`
        section: {part: {geoms: [...], bodies: [...]}} in priority order."""
        if not isinstance(mapping, dict) or not mapping:
            raise ValueError("labels: expected a non-empty mapping of label -> patterns")
        rules = [LabelRule(s.label, s.geom_patterns, s.body_patterns) for s in objects.values()]
        for key, entry in mapping.items():
            if key in objects:
                raise ValueError(
                    f"labels.{key}: an object's patterns are declared in objects.yaml "
                    "(label_patterns, else its geoms and body)"
                )
            try:
                label = Label.from_key(str(key))
            except ValueError as exc:
                raise ValueError(
                    f"labels.{key}: {exc}; objects are declared in objects.yaml "
                    f"({', '.join(objects)})"
                ) from None
            if label is Label.BACKGROUND:
                raise ValueError(
                    "labels: 'background' is implicit (no match) and takes no patterns"
                )
            if not isinstance(entry, dict):
                raise ValueError(f"labels.{key}: expected a mapping with 'geoms' and/or 'bodies'")
            unknown = set(entry) - {"geoms", "bodies"}
            if unknown:
                raise ValueError(f"labels.{key}: unknown keys {sorted(unknown)}")
            geoms = tuple(str(p) for p in entry.get("geoms", []) or [])
            bodies = tuple(str(p) for p in entry.get("bodies", []) or [])
            if not geoms and not bodies:
                raise ValueError(f"labels.{key}: no geom or body patterns")
            rules.append(LabelRule(label, geoms, bodies))
        return cls(tuple(rules))

    def label_of(self, geom_name: str, body_name: str) -> int:
        for rule in self.rules:
            if rule.matches(geom_name, body_name):
                return rule.label
        return int(Label.BACKGROUND)


def geom_label_table(model: mujoco.MjModel, patterns: LabelPatterns) -> np.ndarray:
    """Label of every geom of `model`, shape (ngeom,), dtype uint8."""
    table = np.zeros(model.ngeom, dtype=np.uint8)
    for geom_id in range(model.ngeom):
        geom_name = model.geom(geom_id).name
        body_name = model.body(model.geom_bodyid[geom_id]).name
        table[geom_id] = patterns.label_of(geom_name, body_name)
    return table


def labels_from_segmentation(segmentation: np.ndarray, geom_labels: np.ndarray) -> np.ndarray:
    """Per-pixel labels (H, W) uint8 from a MuJoCo segmentation render (H, W, 2) of (id, type).

    Pixels that show no geom (id -1, or another object type) are background.
    """
    seg = np.asarray(segmentation)
    if seg.ndim != 3 or seg.shape[2] != 2:
        raise ValueError(f"segmentation: expected shape (H, W, 2), got {seg.shape}")
    ids, types = seg[..., 0], seg[..., 1]
    # int(): comparing an array with the pybind enum itself goes element by element in Python.
    is_geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0) & (ids < len(geom_labels))
    labels = np.zeros(ids.shape, dtype=np.uint8)
    labels[is_geom] = geom_labels[ids[is_geom]]
    return labels
