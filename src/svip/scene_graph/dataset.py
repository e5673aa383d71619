"""SkillDataset: the decision variables of many demonstrations, as one .npz and one .json.

Layout of a dataset folder:
  skill_dataset.npz   arrays, stacked over samples:
      pick_times (S, K), pick_tau_object (S, K, 7), pick_tau_world (S, K, 7), pick_grasp (S, 7),
      pick_object_pose (S, 7), pick_cloud (S, N, 3),
      biop_q_pre (B, 12), biop_q_eff (B, 12), biop_q_pre_window (sum M, 12) with
      biop_q_pre_window_offsets (B + 1,) (sample i owns rows offsets[i]:offsets[i+1]).
  skill_dataset.json  format version, the npz's sha256, per-sample metadata (demo, arm, object,
      frames; skill, arms, objects, T_pre / T_mid / T_eff, ends_in_contact, graph structures, the
      grasps the skill ends with as "arm/object" -> 7 numbers) and
      each demonstration's skeleton.
Both files are written to a temporary name and renamed into place (the .npz first), so a reader
never sees half a file; the sha256 ties the pair together.
"""

from __future__ import annotations

import hashlib
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from svip.files import FileError, read_json, reraised_naming, write_bytes_atomic, write_json_atomic
from svip.scene_graph.decision_variables import BimanualVariables, PickVariables

FORMAT = "svip-skill-dataset/1"
NPZ_NAME = "skill_dataset.npz"
JSON_NAME = "skill_dataset.json"
SEGMENT_HINT = "run `svip segment DEMOS --out DIR` (it writes the dataset)"


def _stack(arrays: list[np.ndarray], empty_shape: tuple[int, ...]) -> np.ndarray:
    return np.stack(arrays) if arrays else np.zeros((0, *empty_shape))


@dataclass
class SkillDataset:
    picks: list[PickVariables] = field(default_factory=list)
    bimanual: list[BimanualVariables] = field(default_factory=list)
    skeletons: dict[str, list[str]] = field(default_factory=dict)

    def add(
        self,
        demo: str,
        skeleton: list[str],
        picks: list[PickVariables],
        bimanual: list[BimanualVariables],
    ) -> None:
        if demo in self.skeletons:
            raise ValueError(f"demonstration '{demo}' is already in the dataset")
        self.skeletons[demo] = list(skeleton)
        self.picks += picks
        self.bimanual += bimanual

    # -- writing ------------------------------------------------------------------------------
    def _arrays(self) -> dict[str, np.ndarray]:
        windows = [b.q_pre_window for b in self.bimanual]
        offsets = np.cumsum([0] + [len(w) for w in windows])
        return {
            "pick_times": _stack([p.times for p in self.picks], (0,)),
            "pick_tau_object": _stack([p.tau_object for p in self.picks], (0, 7)),
            "pick_tau_world": _stack([p.tau_world for p in self.picks], (0, 7)),
            "pick_grasp": _stack([p.grasp for p in self.picks], (7,)),
            "pick_object_pose": _stack([p.object_pose for p in self.picks], (7,)),
            "pick_cloud": _stack([p.cloud for p in self.picks], (0, 3)),
            "biop_q_pre": _stack([b.q_pre for b in self.bimanual], (12,)),
            "biop_q_eff": _stack([b.q_eff for b in self.bimanual], (12,)),
            "biop_q_pre_window": np.concatenate(windows) if windows else np.zeros((0, 12)),
            "biop_q_pre_window_offsets": offsets.astype(np.int64),
        }

    def _meta(self, sha256: str) -> dict:
        return {
            "format": FORMAT,
            "npz": NPZ_NAME,
            "npz_sha256": sha256,
            "skeletons": self.skeletons,
            "picks": [
                {"demo": p.demo, "arm": p.arm, "object": p.obj, "frames": list(p.frames)}
                for p in self.picks
            ],
            "bimanual": [
                {
                    "demo": b.demo,
                    "skill": b.skill,
                    "arms": list(b.arms),
                    "objects": list(b.objects),
                    "t_pre": list(b.t_pre),
                    "t_mid": list(b.t_mid),
                    "t_eff": list(b.t_eff),
                    "times": list(b.times),
                    "ends_in_contact": b.ends_in_contact,
                    "structures": b.structures,
                    "end_grasps": {k: np.round(v, 6).tolist() for k, v in b.end_grasps.items()},
                }
                for b in self.bimanual
            ],
        }

    def write(self, folder: str | Path) -> Path:
        """Write the dataset into `folder` (created if needed); returns the JSON path."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **self._arrays())
        data = buffer.getvalue()
        write_bytes_atomic(folder / NPZ_NAME, data)
        meta = self._meta(hashlib.sha256(data).hexdigest())
        write_json_atomic(folder / JSON_NAME, meta)
        return folder / JSON_NAME

    # -- reading ------------------------------------------------------------------------------
    @classmethod
    def read(cls, folder: str | Path) -> SkillDataset:
        """Read a dataset folder; a missing, mismatched or malformed file is a ValueError."""
        folder = Path(folder)
        json_path, npz_path = folder / JSON_NAME, folder / NPZ_NAME
        for path in (json_path, npz_path):
            if not path.is_file():
                raise FileError(f"skill dataset: {path} not found", SEGMENT_HINT)
        meta = read_json(json_path, "a skill dataset's description", SEGMENT_HINT)
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
            raise FileError(f"{json_path}: format {got!r}, expected {FORMAT!r}", SEGMENT_HINT)
        data = npz_path.read_bytes()
        if hashlib.sha256(data).hexdigest() != meta.get("npz_sha256"):
            raise FileError(
                f"{npz_path}: does not match {json_path} (sha256 differs: truncated, changed "
                "or of another dataset)",
                SEGMENT_HINT,
            )
        try:
            with np.load(io.BytesIO(data)) as z:
                arrays = {k: z[k] for k in z.files}
            return cls._from(meta, arrays, json_path)
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise reraised_naming(json_path, exc, SEGMENT_HINT) from exc

    @classmethod
    def _from(cls, meta: dict, a: dict[str, np.ndarray], where: Path) -> SkillDataset:
        picks_meta, bi_meta = meta.get("picks", []), meta.get("bimanual", [])
        if len(a["pick_grasp"]) != len(picks_meta) or len(a["biop_q_pre"]) != len(bi_meta):
            raise ValueError(f"{where}: sample counts differ between the JSON and the npz")
        picks = [
            PickVariables(
                demo=m["demo"],
                arm=m["arm"],
                obj=m["object"],
                frames=tuple(m["frames"]),
                times=a["pick_times"][i],
                tau_object=a["pick_tau_object"][i],
                tau_world=a["pick_tau_world"][i],
                grasp=a["pick_grasp"][i],
                object_pose=a["pick_object_pose"][i],
                cloud=a["pick_cloud"][i],
            )
            for i, m in enumerate(picks_meta)
        ]
        off = a["biop_q_pre_window_offsets"]
        bimanual = [
            BimanualVariables(
                demo=m["demo"],
                skill=m["skill"],
                arms=tuple(m["arms"]),
                objects=tuple(m["objects"]),
                t_pre=tuple(m["t_pre"]),
                t_mid=tuple(m["t_mid"]),
                t_eff=tuple(m["t_eff"]),
                times=tuple(m["times"]),
                q_pre=a["biop_q_pre"][i],
                q_eff=a["biop_q_eff"][i],
                q_pre_window=a["biop_q_pre_window"][off[i] : off[i + 1]],
                ends_in_contact=bool(m["ends_in_contact"]),
                structures=m["structures"],
                end_grasps={
                    k: np.array(v, dtype=np.float64) for k, v in m.get("end_grasps", {}).items()
                },
            )
            for i, m in enumerate(bi_meta)
        ]
        return cls(picks, bimanual, {k: list(v) for k, v in meta.get("skeletons", {}).items()})
