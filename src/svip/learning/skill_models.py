"""The learned models of a bimanual skill behind the planner's `SkillModels` interface
(svip.planning.streams), loaded from a folder written by `svip train`:

- sample_tau: the object's SE(3)-equivariant generator P(tau_o | C_o) conditioned on the
  object's current cloud and the world-up direction (world frame in, world gripper poses out,
  (n, K, 4, 4));
- sample_q: the DDPM over <q_pre, q_eff> (n, 24);
- biop_distance: the feasibility validator's predicted closest robot-obstacle distance;
- policy(skill): a runner of the bimanual policy that states the order of the object clouds
  it takes (`objects`) and keeps an object's last cloud while perception does not see it.

The draws themselves are the module functions tau_samples, q_samples and validator_distances,
which the learned services (svip_policy) call too.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from svip.action_layout import ACTION_SIZE, ARM_JOINT_COUNT, GRIPPERS, with_grippers
from svip.learning.checkpoint import CheckpointError, load_model
from svip.learning.generators import QGenerator, TauGenerator
from svip.learning.models_manifest import (
    MANIFEST,
    ManifestError,
    read_models_manifest,
    train_hint,
)
from svip.learning.policy import BimanualPolicy, PolicyRunner
from svip.learning.skill_data import HeldClouds
from svip.learning.validator import FeasibilityValidator


class SkillPolicyRunner(PolicyRunner):
    """PolicyRunner whose step takes the clouds in the order of `objects` (the executive's
    order of the skill's object arguments, sorted: peg, socket); an empty cloud (object
    hidden) is replaced by that object's last seen cloud."""

    def __init__(self, policy: BimanualPolicy, objects: Sequence[str], seed: int = 0) -> None:
        self.objects = tuple(objects)
        if len(self.objects) != policy.config.n_objects:
            raise ValueError(
                f"policy takes {policy.config.n_objects} object clouds, got objects {objects}"
            )
        super().__init__(policy, seed)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.held = HeldClouds(self.objects)

    def step(self, proprio: np.ndarray, clouds: Sequence[np.ndarray]) -> np.ndarray:
        if len(clouds) != len(self.objects):
            raise ValueError(f"expected clouds of {self.objects}, got {len(clouds)} clouds")
        current = self.held.update(dict(zip(self.objects, clouds, strict=True)))
        missing = [o for o, c in zip(self.objects, current, strict=True) if len(c) == 0]
        if missing:
            raise ValueError(f"no cloud of {missing} seen yet; the policy needs every object")
        return super().step(proprio, current)


def nearest_rotations(R: np.ndarray) -> np.ndarray:
    """The rotations (..., 3, 3) nearest to R (SVD projection onto SO(3))."""
    u, _, vt = np.linalg.svd(R)
    d = np.sign(np.linalg.det(u @ vt))
    u = u.copy()
    u[..., :, 2] *= d[..., None]
    return u @ vt


def _generator(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(int(seed))


# The three draws below are the whole of what the planner's streams ask of a skill's models.
# They are module functions so that the planner in process (LearnedSkillModels) and the
# learned services of svip_policy (the switching-condition and feasibility nodes) compute them
# by the same code: the same seed gives the same numbers either way, hence the same plans.


def check_skill(asked: str, served: str) -> None:
    """A ValueError when a skill's models are asked about another skill."""
    if asked != served:
        raise ValueError(f"unknown skill '{asked}' (these models are of '{served}')")


def tau_samples(
    model: TauGenerator,
    obj: str,
    cloud: np.ndarray,
    n: int,
    seed: int,
    up: Sequence[float] | None = None,
) -> np.ndarray:
    """(n, K, 4, 4) world gripper poses of `model` (the generator of `obj`) for its world cloud
    (M, 3), drawn from a generator seeded with `seed` alone; rotations projected onto SO(3).
    Non-finite points are dropped. `up`: the world-up direction (default: the generator's
    world_up, the up of the world frame it was trained in; a generator trained without the up
    input takes none)."""
    cloud = np.asarray(cloud, dtype=np.float32)
    if cloud.ndim != 2 or cloud.shape[1] != 3:
        raise ValueError(f"cloud of '{obj}' must be (M, 3), got {cloud.shape}")
    cloud = cloud[np.all(np.isfinite(cloud), axis=1)]
    if len(cloud) <= model.config.model.encoder.knn:
        raise ValueError(f"cloud of '{obj}' has {len(cloud)} finite points; too few")
    if model.uses_up:
        up = torch.as_tensor(model.config.world_up if up is None else up)
    elif up is not None:
        raise ValueError(f"the tau generator of '{obj}' was trained without the up input")
    traj = model.sample(torch.from_numpy(cloud), int(n), _generator(seed), up=up)
    out = np.zeros((int(n), model.horizon, 4, 4))
    out[..., :3, :3] = nearest_rotations(traj.rotations.double().numpy())
    out[..., :3, 3] = traj.positions.double().numpy()
    out[..., 3, 3] = 1.0
    return out


def q_samples(model: QGenerator, n: int, seed: int) -> np.ndarray:
    """(n, 24) of the q generator, drawn from a generator seeded with `seed`: q_pre (left 6,
    right 6) then q_eff (left 6, right 6)."""
    return model.sample(int(n), _generator(seed)).double().numpy()


def validator_distances(
    validator: FeasibilityValidator,
    q_start: np.ndarray,
    position: np.ndarray,
    feature: np.ndarray,
) -> np.ndarray:
    """Predicted closest robot-obstacle distance (N,) over the skill started at each of
    q_start (N, 12) (left 6, right 6), for one obstacle (position (3,), feature (5,)).
    A 14-number validator gets the grippers' mean value of its training starts."""
    q = np.atleast_2d(np.asarray(q_start, dtype=np.float64))
    if q.shape[1] != ARM_JOINT_COUNT:
        raise ValueError(f"q_start must be (N, {ARM_JOINT_COUNT}), got {q.shape}")
    p = np.asarray(position, dtype=np.float64).reshape(-1)
    f = np.asarray(feature, dtype=np.float64).reshape(-1)
    if p.shape != (3,) or f.shape != (5,):
        raise ValueError(f"obstacle: position (3,) and feature (5,), got {p.shape}, {f.shape}")
    if validator.config.q_dim == ACTION_SIZE:
        q = with_grippers(q, validator.input_mean.double().numpy()[GRIPPERS])
    n = len(q)
    return validator.predict(q, np.tile(p, (n, 1)), np.tile(f, (n, 1))).astype(np.float64)


class LearnedSkillModels:
    """One skill's trained models in this process, as the planner's SkillModels (has_tau,
    sample_tau, sample_q, biop_distance) plus `policy(skill)`; `load(folder)` reads a
    `svip train` folder."""

    def __init__(
        self,
        skill: str,
        q_model: QGenerator,
        tau_models: dict[str, TauGenerator],
        validator: FeasibilityValidator,
        policy_model: BimanualPolicy | None,
        policy_objects: Sequence[str],
        manifest: dict[str, Any],
    ) -> None:
        self.skill = skill
        self.q_model = q_model
        self.tau_models = tau_models
        self.validator = validator
        self.policy_model = policy_model
        self.policy_objects = tuple(policy_objects)
        self.manifest = manifest

    @classmethod
    def load(cls, folder: str | Path, skill: str | None = None) -> LearnedSkillModels:
        """From a `svip train` folder (manifest.json and its checkpoints); given `skill`, they
        must be that skill's (a ValueError names the skill its manifest says)."""
        folder = Path(folder)
        manifest = read_models_manifest(folder, skill)
        try:
            return cls._load(folder, manifest)
        except CheckpointError as exc:
            hint = train_hint(manifest.get("skill"))
            raise CheckpointError(exc.reason, exc.hint or hint) from exc

    @classmethod
    def _load(cls, folder: Path, manifest: dict[str, Any]) -> LearnedSkillModels:
        parts = manifest["parts"]
        for need in ("q_generator", "validator"):
            if need not in parts:
                raise ManifestError(
                    f"{folder / MANIFEST}: no '{need}' part",
                    f"run `svip train --skill {manifest.get('skill')} --parts {need}`",
                )
        taus = {
            rec["metrics"]["object"]: load_model(folder / rec["checkpoint"], "tau_generator")[0]
            for name, rec in parts.items()
            if name.startswith("tau_")
        }
        policy, objects = None, ()
        if "policy" in parts:
            policy = load_model(folder / parts["policy"]["checkpoint"], "policy")[0]
            objects = tuple(parts["policy"]["metrics"]["objects"])
        return cls(
            skill=str(manifest["skill"]),
            q_model=load_model(folder / parts["q_generator"]["checkpoint"], "q_generator")[0],
            tau_models=taus,
            validator=load_model(folder / parts["validator"]["checkpoint"], "validator")[0],
            policy_model=policy,
            policy_objects=objects,
            manifest=manifest,
        )

    # -- SkillModels ------------------------------------------------------------------------
    def has_tau(self, obj: str) -> bool:
        return obj in self.tau_models

    def sample_tau(
        self,
        obj: str,
        cloud: np.ndarray,
        n: int,
        seed: int,
        frame: np.ndarray | None = None,
        up: Sequence[float] | None = None,
    ) -> np.ndarray:
        """(n, K, 4, 4) world gripper poses approaching and grasping `obj` (tau_samples);
        `frame` (the perceived object frame) is not used: the generator is conditioned on the
        cloud alone."""
        if obj not in self.tau_models:
            raise ValueError(f"no tau generator for '{obj}' (have {sorted(self.tau_models)})")
        return tau_samples(self.tau_models[obj], obj, cloud, n, seed, up)

    def sample_q(self, skill: str, n: int, seed: int) -> np.ndarray:
        """(n, 24): q_pre (left 6, right 6) then q_eff (left 6, right 6) (q_samples)."""
        check_skill(skill, self.skill)
        return q_samples(self.q_model, n, seed)

    def biop_distance(
        self, skill: str, q_start: np.ndarray, position: np.ndarray, feature: np.ndarray
    ) -> np.ndarray:
        """Predicted closest robot-obstacle distance (N,) (validator_distances)."""
        check_skill(skill, self.skill)
        return validator_distances(self.validator, q_start, position, feature)

    # -- the policy -------------------------------------------------------------------------
    def policy(self, skill: str, seed: int = 0) -> SkillPolicyRunner:
        """A runner of the skill's policy; `runner.objects` is the order of its clouds."""
        check_skill(skill, self.skill)
        if self.policy_model is None:
            raise ValueError(f"no policy trained for '{self.skill}' (svip train --parts policy)")
        return SkillPolicyRunner(self.policy_model, self.policy_objects, seed)
