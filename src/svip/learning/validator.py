"""The feasibility validator xi (paper Section III-C): an MLP predicting delta, the closest
distance between the robot (arms and held objects) and an obstacle over a bimanual skill,
from the skill's start configuration q, the obstacle's position p (3) and its shape feature
nu (5: [is_box, is_cylinder, 3 sizes], svip.collision.Shape.feature).

SafeBiOp(a, q_l, q_r) holds when the predicted delta clears the margin for every obstacle
(every object on the table that the skill does not manipulate).

Inputs are normalized by stored mean / std buffers; the output is learned in units of
`delta_clip` with targets clipped to [0, delta_clip] (beyond it an obstacle is simply far).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from svip.action_layout import ACTION_SIZE, ARM_BLOCK_SIZE, ARM_DOF, ARM_JOINT_COUNT

POSITION_DIM = 3
FEATURE_DIM = 5


@dataclass(frozen=True)
class ValidatorConfig:
    # ACTION_SIZE (14): the action layout, with grippers; ARM_JOINT_COUNT (12): the arm joints
    q_dim: int = ACTION_SIZE
    hidden: int = 128
    layers: int = 3
    delta_clip: float = 0.3

    def __post_init__(self) -> None:
        if self.q_dim not in (ARM_JOINT_COUNT, ACTION_SIZE):
            raise ValueError(
                f"validator q_dim must be {ARM_JOINT_COUNT} or {ACTION_SIZE}, got {self.q_dim}"
            )
        if self.delta_clip <= 0:
            raise ValueError("delta_clip must be positive")

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> ValidatorConfig:
        types = {"q_dim": int, "hidden": int, "layers": int, "delta_clip": float}
        unknown = set(raw) - set(types)
        if unknown:
            raise ValueError(f"validator config: unknown keys {sorted(unknown)}")
        return cls(**{k: types[k](v) for k, v in raw.items()})

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Obstacle:
    """An obstacle as the validator sees it: its position and shape feature."""

    position: np.ndarray  # (3,)
    feature: np.ndarray  # (5,)

    def __post_init__(self) -> None:
        p = np.asarray(self.position, dtype=np.float64).reshape(-1)
        f = np.asarray(self.feature, dtype=np.float64).reshape(-1)
        if p.shape != (3,) or f.shape != (5,):
            raise ValueError(f"obstacle: position (3,) and feature (5,), got {p.shape}, {f.shape}")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(f))):
            raise ValueError("obstacle position / feature contains NaN or inf")
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "feature", f)

    @classmethod
    def from_shape(cls, shape: Any) -> Obstacle:
        """From a svip.collision.Shape (anything with `position` and `feature`)."""
        return cls(shape.position, shape.feature)


class FeasibilityValidator(nn.Module):
    kind = "validator"

    def __init__(self, config: ValidatorConfig | None = None) -> None:
        super().__init__()
        self.config = config or ValidatorConfig()
        c = self.config
        layers: list[nn.Module] = []
        width = self.input_dim
        for _ in range(c.layers):
            layers += [nn.Linear(width, c.hidden), nn.SiLU()]
            width = c.hidden
        layers.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*layers)
        self.register_buffer("input_mean", torch.zeros(self.input_dim))
        self.register_buffer("input_std", torch.ones(self.input_dim))

    @property
    def input_dim(self) -> int:
        return self.config.q_dim + POSITION_DIM + FEATURE_DIM

    def config_dict(self) -> dict[str, Any]:
        return self.config.to_dict()

    @classmethod
    def from_config_dict(cls, raw: dict[str, Any]) -> FeasibilityValidator:
        return cls(ValidatorConfig.from_dict(raw))

    def _check(self, inputs: torch.Tensor) -> None:
        if inputs.dim() != 2 or inputs.shape[1] != self.input_dim:
            raise ValueError(f"validator inputs must be (B, {self.input_dim}) = [q, p, nu]")
        if not torch.isfinite(inputs).all():
            raise ValueError("validator inputs contain NaN or inf")

    def fit_normalization(self, inputs: torch.Tensor) -> None:
        self._check(inputs)
        std = inputs.std(0)
        self.input_mean.copy_(inputs.mean(0))
        self.input_std.copy_(torch.where(std < 1e-6, torch.ones_like(std), std))

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """[q, p, nu] (B, input_dim) -> predicted delta (B,) in metres."""
        self._check(inputs)
        x = (inputs - self.input_mean) / self.input_std
        return self.net(x).squeeze(-1) * self.config.delta_clip

    def loss(self, inputs: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
        """Smooth L1 between prediction and the clipped target, in units of delta_clip."""
        clip = self.config.delta_clip
        target = delta.clamp(0.0, clip) / clip
        pred = self(inputs) / clip
        return nn.functional.smooth_l1_loss(pred, target, beta=0.05)

    @torch.no_grad()
    def predict(self, q: np.ndarray, positions: np.ndarray, features: np.ndarray) -> np.ndarray:
        """Predicted delta (B,) for rows q (B, q_dim), p (B, 3), nu (B, 5), as numpy."""
        inputs = np.concatenate(
            [np.atleast_2d(q), np.atleast_2d(positions), np.atleast_2d(features)], axis=1
        )
        dtype = self.input_mean.dtype
        return self(torch.as_tensor(inputs, dtype=dtype)).clamp_min(0.0).numpy()


def start_configuration(q_l: np.ndarray, q_r: np.ndarray, q_dim: int) -> np.ndarray:
    """The validator's q from each arm's configuration (6 joints, or 6 joints + gripper)."""
    q_l = np.asarray(q_l, dtype=np.float64).reshape(-1)
    q_r = np.asarray(q_r, dtype=np.float64).reshape(-1)
    for name, q in (("q_l", q_l), ("q_r", q_r)):
        if q.shape not in ((ARM_DOF,), (ARM_BLOCK_SIZE,)):
            raise ValueError(
                f"{name}: expected {ARM_DOF} joints (+ optional gripper), got {q.shape}"
            )
        if not np.all(np.isfinite(q)):
            raise ValueError(f"{name} contains NaN or inf")
    if q_dim == ARM_JOINT_COUNT:
        return np.concatenate([q_l[:ARM_DOF], q_r[:ARM_DOF]])
    if q_l.shape != (ARM_BLOCK_SIZE,) or q_r.shape != (ARM_BLOCK_SIZE,):
        raise ValueError(
            f"this validator takes {ACTION_SIZE}-number configurations: "
            f"give {ARM_BLOCK_SIZE} per arm"
        )
    return np.concatenate([q_l, q_r])


def check_feasibility(
    model: FeasibilityValidator,
    q: np.ndarray,
    obstacles: Sequence[Obstacle],
    margin: float,
) -> tuple[np.ndarray, np.ndarray]:
    """For start configurations q (B, q_dim) and M obstacles: predicted deltas (B, M) and
    verdicts (B,), True where every delta clears the margin (no obstacles: all True)."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    if q.shape[1] != model.config.q_dim:
        raise ValueError(f"configurations must be (B, {model.config.q_dim}), got {q.shape}")
    if not margin >= 0:
        raise ValueError(f"margin must be a non-negative number, got {margin}")
    b, m = q.shape[0], len(obstacles)
    if m == 0:
        return np.zeros((b, 0)), np.ones(b, dtype=bool)
    pos = np.stack([o.position for o in obstacles])
    feat = np.stack([o.feature for o in obstacles])
    deltas = model.predict(np.repeat(q, m, axis=0), np.tile(pos, (b, 1)), np.tile(feat, (b, 1)))
    deltas = deltas.reshape(b, m)
    return deltas, np.all(deltas > margin, axis=1)


def safe_biop(
    model: FeasibilityValidator,
    q_l: np.ndarray,
    q_r: np.ndarray,
    obstacles: Sequence[Obstacle | Any],
    margin: float,
) -> bool:
    """SafeBiOp: True when the skill started at <q_l, q_r> keeps every obstacle beyond the
    margin (predicted). Obstacles: Obstacle or svip.collision.Shape objects."""
    obs = [o if isinstance(o, Obstacle) else Obstacle.from_shape(o) for o in obstacles]
    q = start_configuration(q_l, q_r, model.config.q_dim)
    _, safe = check_feasibility(model, q[None], obs, margin)
    return bool(safe[0])
