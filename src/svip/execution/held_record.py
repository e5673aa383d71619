"""The executive's held-object record on disk, so that the executive of a restarted planner goes
on holding what its predecessor held instead of planning from the held object as perceived.

Why: a camera sees a held object badly (svip.execution.held). On development seed 7001 the
planner was killed 0.65 s into pick(left, socket); the bridge ran the pick to its end and the
restarted planner's executive, with no account, saw the lifted socket as a box 22 cm tall (its
mask bled onto the gripper above it), 2 cm and 10 degrees off its grasp: no plan within 60 s.
From the same saved cell state with the grasp fixed from the socket's resting view, the plan
came in 1.4 s.

What: the executive's account (arm -> object, its grasp, the object as seen resting before the
pick), the pick under way when the record was written (arm, object, the object as last seen
resting: a pick is fixed only once verified, and a planner killed mid-pick dies before that),
and the objects' heights seen while they rested, with the cell's episode token (without its
restoration count: a restored bridge goes on with the same episode). One file,
`executive_held.json`, in the planner's state folder, written at each step's start and end.

Restored only into the same episode and only as far as the cell's own sense agrees now (the
joints and perception, never the simulator): an account whose gripper opened is not restored;
the pick under way is fixed as the executive fixes a verified pick (straight up by the lift
from where it was seen resting) when that arm's gripper is closed on something and the object
is seen lifted or not seen; otherwise it did not take. What is restored is then checked as any
account is (HeldObjects.apply: closed on nothing, seen fallen or away from the grasp: dropped).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from svip.action_layout import GRIPPER
from svip.cell.kinematics import gripper_poses
from svip.execution.held import HeldObject
from svip.files import FileError, JsonStateFile, checked_document, finite_numbers, floats
from svip.planning.scene import PerceivedObject, PlanningScene

if TYPE_CHECKING:
    from svip.execution.executive import Executive

FORMAT = "svip-executive-held/1"
FILE_NAME = "executive_held.json"
_KEYS = {"format", "episode", "held", "picking", "heights", "written_at"}


@dataclass(frozen=True)
class HeldRecord:
    """What a restarted executive needs of its predecessor's account (the module docstring)."""

    episode: str
    held: dict[str, tuple[str, HeldObject]] = field(default_factory=dict)  # arm -> object, held
    # a pick started, not yet verified: (arm, object, the object as last seen resting)
    picking: tuple[str, str, PerceivedObject] | None = None
    heights: dict[str, float] = field(default_factory=dict)
    written_at: float = 0.0


def record_of(executive: Executive, episode: str, picking: tuple[str, str] | None) -> HeldRecord:
    """The record of `executive` now; `picking`: (arm, object) of the pick it starts."""
    pick = None
    if picking is not None and (resting := executive.resting.get(picking[1])) is not None:
        pick = (*picking, resting)
    return HeldRecord(
        episode, dict(executive.holding.held), pick, dict(executive.heights), time.time()
    )


def restore(
    executive: Executive, record: HeldRecord, scene: PlanningScene, release_opening: float
) -> list[str]:
    """Give a fresh `executive` what `record` holds as far as `scene` (the cell as now seen)
    agrees (the module docstring); `release_opening`: a gripper opened above this holds
    nothing (the scene graph's AtGrasp off threshold). Returns what was restored and what not,
    one line each."""
    said: list[str] = []
    min_opening = executive.settings.grasp_min_opening
    for arm, (obj, held) in record.held.items():
        opening = float(scene.q[GRIPPER[arm]])
        if opening > release_opening:
            said.append(f"{obj}: the {arm} gripper is open ({opening:.2f}): not held")
            continue
        executive.holding.picked(arm, obj, held)
        executive.touched.add(obj)
        said.append(f"{obj} held by {arm} at the grasp of its pick")
    if record.picking is not None:
        arm, obj, before = record.picking
        opening = float(scene.q[GRIPPER[arm]])
        seen = scene.objects.get(obj)
        if executive.holding.holding(arm) is not None:
            pass  # the arm holds what the record says
        elif not min_opening <= opening <= release_opening:
            said.append(f"pick {obj}: the {arm} gripper at {opening:.2f}: the pick did not take")
        elif seen is not None and not executive._lifted(before, seen):
            said.append(f"pick {obj}: still seen on the table: the pick did not take")
        else:
            gripper = gripper_poses(scene.q)[arm]
            lift = executive.settings.lift_height
            executive.holding.picked(arm, obj, HeldObject.picked(before, lift, gripper))
            executive.touched.add(obj)
            said.append(f"pick {obj}: the {arm} gripper closed on it and it is lifted: held")
    executive.heights.update(record.heights)
    return said


# -- the file ----------------------------------------------------------------------------------
def document(record: HeldRecord) -> dict:
    return {
        "format": FORMAT,
        "episode": record.episode,
        "held": {
            arm: {"object": obj, "grasp": floats(h.grasp), "model": _model_doc(h.model)}
            for arm, (obj, h) in record.held.items()
        },
        "picking": None
        if record.picking is None
        else {
            "arm": record.picking[0],
            "object": record.picking[1],
            "model": _model_doc(record.picking[2]),
        },
        "heights": {n: float(h) for n, h in record.heights.items()},
        "written_at": float(record.written_at),
    }


def parse(doc: object, path: Path) -> HeldRecord:
    """A record from its JSON document; FileError naming the file and what is wrong."""
    doc = checked_document(doc, path, FORMAT, _KEYS, "an executive's held record", episode=True)
    try:
        episode = doc["episode"]
        held = {}
        for arm, entry in dict(doc["held"]).items():
            _arm(arm)
            grasp = finite_numbers(entry["grasp"], 16, "grasp").reshape(4, 4)
            held[arm] = (_name(entry["object"]), HeldObject(grasp, _model(entry["model"])))
        picking = doc["picking"]
        if picking is not None:
            picking = (_arm(picking["arm"]), _name(picking["object"]), _model(picking["model"]))
        heights = {_name(n): float(h) for n, h in dict(doc["heights"]).items()}
        written_at = float(doc["written_at"])
    except (TypeError, ValueError, KeyError, AttributeError) as exc:
        raise FileError(f"{path}: an executive's held record with a bad value ({exc!r})") from exc
    return HeldRecord(episode, held, picking, heights, written_at)


class HeldRecordFile(JsonStateFile):
    """The executive's held record file in `folder` (see the module docstring): `read()` the
    HeldRecord or None, `write(record)`."""

    def __init__(self, folder: str | Path) -> None:
        super().__init__(folder, FILE_NAME, "an executive's held record", parse)

    def write(self, record: HeldRecord) -> None:
        self.write_document(document(record))


def _model_doc(model: PerceivedObject) -> dict:
    return {
        "name": model.name,
        "cloud": np.asarray(model.cloud, dtype=float).round(5).tolist(),
        "centre": floats(model.centre),
        "yaw": float(model.yaw),
        "half_extents": floats(model.half_extents),
        "height": None if model.height is None else float(model.height),
    }


def _model(doc: dict) -> PerceivedObject:
    cloud = np.asarray(doc["cloud"], dtype=float)
    if cloud.ndim != 2 or cloud.shape[1] != 3 or not len(cloud) or not np.isfinite(cloud).all():
        raise ValueError(f"cloud: expected N x 3 finite numbers, got shape {cloud.shape}")
    height = doc["height"]
    return PerceivedObject(
        _name(doc["name"]),
        cloud,
        finite_numbers(doc["centre"], 3, "centre"),
        float(finite_numbers([doc["yaw"]], 1, "yaw")[0]),
        finite_numbers(doc["half_extents"], 3, "half extents"),
        None if height is None else float(finite_numbers([height], 1, "height")[0]),
    )


def _arm(value: object) -> str:
    if value not in GRIPPER:
        raise ValueError(f"arm: expected one of {sorted(GRIPPER)}, got {value!r}")
    return str(value)


def _name(value: object) -> str:
    if not isinstance(value, str) or not value:
        raise ValueError(f"expected a name, got {value!r}")
    return value
