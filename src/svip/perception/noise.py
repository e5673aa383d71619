"""An optional depth-noise model of a single RealSense D4xx stereo camera.

Applied to a clean rendered depth image (metres, 0 = missing):
1. Gaussian depth noise whose sigma grows with depth: sigma(z) = sigma_base + k * z^2
   (stereo depth error grows with the square of the distance).
2. Missing pixels along depth steps (object borders), where stereo matching fails.
3. Random pixel dropout.
4. Quantization to the depth unit (1 mm for a D4xx).
Every draw comes from the given seed or numpy Generator, so a frame is reproducible.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.ndimage import binary_dilation

from svip.perception.camera import Frame


@dataclass(frozen=True)
class NoiseParams:
    """Parameters of the depth-noise model (the `noise:` section of perception.yaml)."""

    enabled: bool = False
    seed: int = 0
    sigma_base_m: float = 0.001
    sigma_quadratic_per_m: float = 0.002
    dropout_prob: float = 0.01
    edge_threshold_m: float = 0.01
    edge_drop_prob: float = 0.6
    edge_width_px: int = 1
    depth_unit_m: float = 0.001

    def __post_init__(self) -> None:
        for name in ("dropout_prob", "edge_drop_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"noise.{name} must be in [0, 1], got {getattr(self, name)}")
        for name in ("sigma_base_m", "sigma_quadratic_per_m", "edge_threshold_m", "depth_unit_m"):
            if getattr(self, name) < 0:
                raise ValueError(f"noise.{name} must be >= 0, got {getattr(self, name)}")
        if self.edge_width_px < 0:
            raise ValueError("noise.edge_width_px must be >= 0")

    @classmethod
    def from_mapping(cls, mapping: dict[str, Any]) -> NoiseParams:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(mapping) - names
        if unknown:
            raise ValueError(f"noise: unknown keys {sorted(unknown)} (known: {sorted(names)})")
        return cls(**mapping)


def depth_sigma(depth: np.ndarray, params: NoiseParams) -> np.ndarray:
    """Standard deviation (m) of the depth noise at each pixel's depth."""
    return params.sigma_base_m + params.sigma_quadratic_per_m * np.square(depth)


def depth_edges(depth: np.ndarray, threshold_m: float, width_px: int) -> np.ndarray:
    """Mask of pixels within width_px of a step larger than threshold_m to a neighbour pixel
    (including steps to missing pixels)."""
    steps = np.zeros(depth.shape, dtype=bool)
    dv = np.abs(np.diff(depth, axis=0)) > threshold_m
    du = np.abs(np.diff(depth, axis=1)) > threshold_m
    steps[:-1, :] |= dv
    steps[1:, :] |= dv
    steps[:, :-1] |= du
    steps[:, 1:] |= du
    if width_px > 1:
        steps = binary_dilation(steps, iterations=width_px - 1)
    return steps if width_px > 0 else np.zeros_like(steps)


def add_depth_noise(
    depth: np.ndarray, params: NoiseParams, rng: np.random.Generator | int | None = None
) -> np.ndarray:
    """A noisy copy of `depth` (float32 metres, 0 = missing). `rng` defaults to params.seed."""
    depth = np.asarray(depth, dtype=np.float32)
    if depth.ndim != 2 or depth.size == 0:
        raise ValueError(f"depth: expected a non-empty (H, W) image, got shape {depth.shape}")
    if not np.isfinite(depth).all():
        raise ValueError("depth: NaN or infinite values (missing pixels must be 0)")
    gen = (
        rng
        if isinstance(rng, np.random.Generator)
        else np.random.default_rng(params.seed if rng is None else rng)
    )
    valid = depth > 0
    noisy = depth + gen.standard_normal(depth.shape).astype(np.float32) * depth_sigma(
        depth, params
    ).astype(np.float32)
    edges = depth_edges(depth, params.edge_threshold_m, params.edge_width_px)
    missing = ~valid
    missing |= edges & (gen.random(depth.shape) < params.edge_drop_prob)
    missing |= gen.random(depth.shape) < params.dropout_prob
    if params.depth_unit_m > 0:
        noisy = np.round(noisy / params.depth_unit_m) * params.depth_unit_m
    noisy[missing | (noisy <= 0)] = 0.0
    return noisy.astype(np.float32)


def noisy_frame(
    frame: Frame, params: NoiseParams, rng: np.random.Generator | int | None = None
) -> Frame:
    """The frame with noisy depth; missing pixels keep their label but have depth 0."""
    return dataclasses.replace(frame, depth=add_depth_noise(frame.depth, params, rng))
