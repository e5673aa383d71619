"""The grasps a learned bimanual skill can start from: those its demonstrations started from.

A policy learned from a few demonstrations handles the objects held about as they were held
there, no more: the insertion policy, shown the socket held along the gripper's axis, failed
every time it was held 2.5-3.5 degrees off it (the grasp generator's samples spread over some
+-5 degrees), and again when the peg had slid 2 cm along the fingers in a failed attempt. The
skill's precondition (BiHoldGrasp a h o g, certified by the test stream test-biop-grasp) admits
a grasp g of o by h when, with o held at g, o's long axis lies within `max_axis_deg` of its
axis in one demonstrated grasp and o's centre within `max_offset_m` of its centre there (both in
the gripper's frame; the perceived boxes are symmetric under a half turn about their vertical
axis, which moves neither the centre nor the axis's line).

Grasps are gripper poses in the object's frame (4x4), as the streams and the scene graph give
them; the demonstrated ones are the skill dataset's picks (svip segment) by the arm that holds
the object at the skill's start.

The grasps a skill ends with (BiGrasp a h o g, from the stream sample-biop-grasp: the handoff's
taker) are the demonstrations' too: the taker's gripper in the object's frame at the end of
each demonstration's T_eff (`end_grasps`, the file's `end_roles`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from svip.config import config_dir
from svip.files import FileError, read_json, reraised_naming, write_json_atomic

GRASPS_NAME = "skill_grasps.json"


@dataclass(frozen=True)
class GraspTolerance:
    """The window around the demonstrated grasps a skill can start from (`max_*`), and how far
    a sampled grasp outside it may be turned into it (`snap_*`; 0: not at all)."""

    max_axis_deg: float
    max_offset_m: float
    snap_axis_deg: float = 0.0
    snap_offset_m: float = 0.0

    @classmethod
    def from_config(cls, raw: dict) -> GraspTolerance:
        tolerance = cls(
            float(raw["max_axis_deg"]),
            float(raw["max_offset_m"]),
            float(raw.get("snap_axis_deg", 0.0)),
            float(raw.get("snap_offset_m", 0.0)),
        )
        for name in ("max_axis_deg", "max_offset_m", "snap_axis_deg", "snap_offset_m"):
            value = getattr(tolerance, name)
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"skill_grasps.{name} must be a finite number >= 0, got {value}")
        return tolerance


def held_object(grasp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centre, long axis) of an object in the frame of the gripper holding it at `grasp`."""
    inverse = np.linalg.inv(np.asarray(grasp, dtype=np.float64))
    return inverse[:3, 3], inverse[:3, 0]


class SkillGrasps:
    """Demonstrated start grasps per (skill, arm, object), and the tolerance around them."""

    def __init__(
        self, grasps: dict[tuple[str, str, str], np.ndarray], tolerance: GraspTolerance
    ) -> None:
        self.tolerance = tolerance
        self._centres: dict[tuple[str, str, str], np.ndarray] = {}
        self._axes: dict[tuple[str, str, str], np.ndarray] = {}
        self._grasps: dict[tuple[str, str, str], np.ndarray] = {}
        for key, stack in grasps.items():
            self._grasps[key] = np.asarray(stack, dtype=np.float64).reshape(-1, 4, 4)
            held = [held_object(g) for g in self._grasps[key]]
            if not held:
                raise ValueError(f"skill grasps: no demonstrated grasp for {key}")
            self._centres[key] = np.array([c for c, _ in held])
            self._axes[key] = np.array([a / np.linalg.norm(a) for _, a in held])

    def typical(self, skill: str, arm: str, obj: str) -> np.ndarray:
        """The demonstrated grasp (4x4, the gripper in the object's frame) of a role whose held
        object's centre lies nearest the demonstrations' median: one that was demonstrated,
        not an average of rotations."""
        key = (skill, arm, obj)
        centres = self._centres[key]
        nearest = np.argmin(np.linalg.norm(centres - np.median(centres, axis=0), axis=1))
        return self._grasps[key][int(nearest)].copy()

    @property
    def roles(self) -> set[tuple[str, str, str]]:
        """(skill, arm, object) of every object a skill starts holding."""
        return set(self._centres)

    @classmethod
    def from_dataset(
        cls, dataset, roles: Iterable[tuple[str, str, str]], tolerance: GraspTolerance
    ) -> SkillGrasps:
        """From a SkillDataset: the picks of o by h, for each role (skill, h, o)."""
        return cls(demonstrated_grasps(dataset, roles), tolerance)

    @classmethod
    def read(
        cls, paths: str | Path | Iterable[str | Path], tolerance: GraspTolerance
    ) -> SkillGrasps:
        """From the JSON files `svip segment` writes beside the domain (see
        write_skill_grasps): one, or one per skill folder (a role in two is an error)."""
        if isinstance(paths, str | Path):
            paths = [paths]
        grasps: dict[tuple[str, str, str], np.ndarray] = {}
        for path in map(Path, paths):
            for key, stack in _read_grasps(path).items():
                if key in grasps:
                    raise ValueError(f"{path}: the grasps of {key} are given by two files")
                grasps[key] = stack
        return cls(grasps, tolerance)

    def _differences(
        self, key: tuple[str, str, str], grasp: np.ndarray, unseen: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """(axis angles in degrees, centre differences (demonstrated - held) in the gripper's
        frame with the unseen direction taken out, the held axis, the unseen direction in the
        gripper's frame) against every demonstrated grasp of `key`."""
        centre, axis = held_object(grasp)
        axis = axis / np.linalg.norm(axis)
        cosine = np.clip(np.abs(self._axes[key] @ axis), 0.0, 1.0)
        angles = np.degrees(np.arccos(cosine))
        differences = self._centres[key] - centre
        d = None
        if unseen is not None:
            d = np.linalg.inv(np.asarray(grasp, dtype=np.float64))[:3, :3] @ np.asarray(unseen)
            d = d / np.linalg.norm(d)
            differences = differences - np.outer(differences @ d, d)
        return angles, differences, axis, d

    def deviation(
        self, skill: str, arm: str, obj: str, grasp: np.ndarray, unseen: np.ndarray | None = None
    ) -> tuple[float, float]:
        """(axis angle in degrees, centre offset in metres) to the nearest demonstrated grasp
        (nearest by the larger of the two, each over its tolerance). `unseen`: a direction in
        the object's frame along which its centre is not known (up, for a lifted object whose
        height was never seen: a top camera sees how high its top is, not how far down it
        reaches), left out of the offset."""
        angles, differences, _, _ = self._differences((skill, arm, obj), grasp, unseen)
        offsets = np.linalg.norm(differences, axis=1)
        t = self.tolerance
        k = int(np.argmin(np.maximum(angles / t.max_axis_deg, offsets / t.max_offset_m)))
        return float(angles[k]), float(offsets[k])

    def fit(
        self, skill: str, arm: str, obj: str, grasp: np.ndarray, unseen: np.ndarray | None = None
    ) -> np.ndarray | None:
        """The grasp itself where the skill can start from it (`handles`); else, where the
        nearest demonstrated grasp is within the tolerance's snap limits, the grasp turned onto
        that one: the object's axis in the gripper's frame turned (about the object's centre)
        onto the demonstrated axis, and its centre, where it lies beyond `max_offset_m`, moved
        to half of that from the demonstrated centre; else None.

        The learned generator's grasps follow the object's cloud: on the noisy, partly eroded
        clouds of a real camera they come out a few degrees off the axis the perceived box
        gives (2.3-3.7 deg for a peg lying flat at the insertion's ID placement, every one of
        them outside the 2 deg window), and the planner found no grasp the skill could start
        from. Where the grasp is executed is the perceived frame's business either way; the
        skill needs the object held as it was demonstrated, which the turned grasp is."""
        if self.handles(skill, arm, obj, grasp, unseen):
            return np.asarray(grasp, dtype=np.float64)
        t = self.tolerance
        if t.snap_axis_deg <= 0.0 and t.snap_offset_m <= 0.0:
            return None
        key = (skill, arm, obj)
        angles, differences, axis, _ = self._differences(key, grasp, unseen)
        offsets = np.linalg.norm(differences, axis=1)
        excess = np.maximum(offsets - t.max_offset_m, 0.0)
        axis_limit = max(t.snap_axis_deg, t.max_axis_deg)  # each limit at least the window's
        score = np.maximum(angles / axis_limit, excess / max(t.snap_offset_m, 1e-9))
        k = int(np.argmin(score))
        if angles[k] > axis_limit or excess[k] > t.snap_offset_m:
            return None
        held = np.linalg.inv(np.asarray(grasp, dtype=np.float64))  # the object in the gripper
        target = self._axes[key][k] * (1.0 if self._axes[key][k] @ axis >= 0.0 else -1.0)
        turned = held.copy()
        turned[:3, :3] = rotation_between(axis, target) @ held[:3, :3]
        if offsets[k] > t.max_offset_m:
            move = differences[k] * (1.0 - 0.5 * t.max_offset_m / offsets[k])
            turned[:3, 3] = held[:3, 3] + move
        return np.linalg.inv(turned)

    def handles(
        self, skill: str, arm: str, obj: str, grasp: np.ndarray, unseen: np.ndarray | None = None
    ) -> bool:
        """Whether skill `skill` can start with `arm` holding `obj` at `grasp`; a role the
        demonstrations do not have constrains nothing."""
        if (skill, arm, obj) not in self._centres:
            return True
        angle, offset = self.deviation(skill, arm, obj, grasp, unseen)
        return angle <= self.tolerance.max_axis_deg and offset <= self.tolerance.max_offset_m


GRASPS_HINT = "run `svip segment DEMOS --out DIR` and copy the skill's skill_grasps.json"


def _read_grasps(path: Path, key: str = "roles") -> dict[tuple[str, str, str], np.ndarray]:
    """The grasps of each (skill, arm, object) under `key` of a skill grasps file ('roles': the
    start grasps, 'end_roles': those a skill ends with; absent, none)."""
    raw = read_json(path, "a skill grasps file", GRASPS_HINT)
    try:
        grasps = {
            (r["skill"], r["arm"], r["object"]): np.array(r["grasps"], dtype=np.float64)
            for r in (raw[key] if key == "roles" else raw.get(key, []))
        }
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise reraised_naming(path, _described(exc), GRASPS_HINT) from exc
    for role, stack in grasps.items():
        _check_stack(stack, f"{path}: grasps of {role}")
    return grasps


def _described(exc: Exception) -> Exception:
    if isinstance(exc, KeyError):
        return ValueError(f"not a skill grasps file (no key {exc})")
    return ValueError(f"not a skill grasps file ({type(exc).__name__}: {exc})")


def _check_stack(stack: np.ndarray, where: str) -> None:
    if stack.ndim != 3 or stack.shape[1:] != (4, 4) or not np.all(np.isfinite(stack)):
        raise FileError(f"{where} must be finite 4x4 matrices", GRASPS_HINT)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector `a` onto unit vector `b` (not opposite)."""
    a = np.asarray(a, dtype=np.float64) / np.linalg.norm(a)
    b = np.asarray(b, dtype=np.float64) / np.linalg.norm(b)
    v, c = np.cross(a, b), float(a @ b)
    if c <= -1.0 + 1e-12:
        raise ValueError("rotation_between: opposite vectors have no smallest rotation")
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def demonstrated_grasps(
    dataset, roles: Iterable[tuple[str, str, str]]
) -> dict[tuple[str, str, str], np.ndarray]:
    """The picks of o by h in a SkillDataset (gripper poses in o's frame), per role (a, h, o)."""
    from svip.planning.demonstration_models import pose7_to_matrix

    grasps = {}
    for skill, arm, obj in roles:
        picks = [p for p in dataset.picks if p.arm == arm and p.obj == obj]
        grasps[(skill, arm, obj)] = np.array([pose7_to_matrix(p.grasp) for p in picks])
    return grasps


def demonstrated_end_grasps(dataset) -> dict[tuple[str, str, str], np.ndarray]:
    """The grasps each skill ends with in a SkillDataset, per (skill, arm, object): a stack of
    4x4 gripper poses in the object's frame, one per demonstration."""
    from svip.planning.demonstration_models import pose7_to_matrix

    grasps: dict[tuple[str, str, str], list[np.ndarray]] = {}
    for b in dataset.bimanual:
        for key, pose in b.end_grasps.items():
            arm, obj = key.split("/", 1)
            grasps.setdefault((b.skill, arm, obj), []).append(pose7_to_matrix(pose))
    return {k: np.array(v) for k, v in grasps.items()}


def read_end_grasps(paths: Iterable[str | Path]) -> dict[tuple[str, str, str], np.ndarray]:
    """The `end_roles` of skill grasps files (absent in a skill that ends holding nothing new)."""
    out: dict[tuple[str, str, str], np.ndarray] = {}
    for path in map(Path, paths):
        out.update(_read_grasps(path, "end_roles"))
    return out


def write_skill_grasps(folder: str | Path, dataset, roles: Iterable[tuple[str, str, str]]) -> Path:
    """skill_grasps.json in `folder` (beside the domain svip segment writes): the demonstrated
    start grasps of each role, so that a checkout without the skill dataset checks them too, and
    the grasps the skills end with (`end_roles`, where a skill has any)."""

    def records(grasps: dict) -> list[dict]:
        return [
            {"skill": a, "arm": h, "object": o, "grasps": np.round(g, 6).tolist()}
            for (a, h, o), g in sorted(grasps.items())
        ]

    document: dict = {"roles": records(demonstrated_grasps(dataset, roles))}
    if end := demonstrated_end_grasps(dataset):
        document["end_roles"] = records(end)
    return write_json_atomic(Path(folder) / GRASPS_NAME, document)


def load_skill_grasps(
    raw: dict, roles: Iterable[tuple[str, str, str]], dataset=None, files: Iterable[Path] = ()
) -> SkillGrasps | None:
    """planner.yaml's skill_grasps: the demonstrated grasps from `dataset` (a SkillDataset),
    else the skill folders' files (`files`: each skill's skill_grasps.json, written by svip
    segment), else the skill dataset folder planner.yaml names (relative to the project root);
    None when there is none of them (the skills' grasps are then not checked)."""
    from svip.scene_graph.dataset import NPZ_NAME, SkillDataset

    roles, files = set(roles), [Path(f) for f in files]
    if not raw or not roles:
        return None
    tolerance = GraspTolerance.from_config(raw)
    if dataset is None and files and all(f.is_file() for f in files):
        return SkillGrasps.read(files, tolerance)
    if dataset is None:
        folder = Path(raw["dataset"])
        folder = folder if folder.is_absolute() else config_dir().parent / folder
        if not (folder / NPZ_NAME).is_file():
            return None
        dataset = SkillDataset.read(folder)
    return SkillGrasps.from_dataset(dataset, roles, tolerance)


__all__ = [
    "GRASPS_NAME",
    "GraspTolerance",
    "SkillGrasps",
    "demonstrated_end_grasps",
    "demonstrated_grasps",
    "held_object",
    "load_skill_grasps",
    "read_end_grasps",
    "rotation_between",
    "write_skill_grasps",
]
