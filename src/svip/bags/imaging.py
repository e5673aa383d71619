"""Camera frames as recorded: integer subsampling, 16-bit depth units, matching intrinsics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Subsampling:
    """Keep every `step`-th row/column starting at `offset` (rows, columns)."""

    step: tuple[int, int]
    offset: tuple[int, int]

    @classmethod
    def between(cls, source: tuple[int, int], target: tuple[int, int]) -> Subsampling:
        """The subsampling from a (H, W) frame to (h, w); H, W must be multiples of h, w."""
        steps = []
        for axis, have, want in zip(("height", "width"), source, target, strict=True):
            if have < want or have % want:
                raise ValueError(
                    f"camera frame {axis} {have} is not a multiple of the recorded {axis} "
                    f"{want} (frame {source[0]}x{source[1]}, recorded {target[0]}x{target[1]})"
                )
            steps.append(have // want)
        return cls(step=(steps[0], steps[1]), offset=(steps[0] // 2, steps[1] // 2))

    def apply(self, image: np.ndarray) -> np.ndarray:
        (sy, sx), (oy, ox) = self.step, self.offset
        return np.ascontiguousarray(image[oy::sy, ox::sx])

    def intrinsics(self, K: np.ndarray) -> np.ndarray:
        """K of the subsampled frame: pixel (u, v) there is pixel (s u + o, s v + o) here."""
        (sy, sx), (oy, ox) = self.step, self.offset
        scaled = np.array(K, dtype=np.float64)
        scaled[0, :] = (scaled[0, :] - ox * scaled[2, :]) / sx
        scaled[1, :] = (scaled[1, :] - oy * scaled[2, :]) / sy
        return scaled


def depth_to_units(depth_m: np.ndarray, depth_scale: float) -> np.ndarray:
    """Metres to uint16 depth units (rounded); NaN, inf, <= 0 or out-of-range depths become 0."""
    units = np.asarray(depth_m, dtype=np.float64) / depth_scale
    valid = np.isfinite(units) & (units >= 0.5) & (units < 65535.5)
    out = np.zeros(units.shape, dtype=np.uint16)
    out[valid] = np.rint(units[valid]).astype(np.uint16)
    return out
