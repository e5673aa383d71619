"""The real camera's frames as the graph takes them: the aligned depth paired with the labels the
segmentation model made of the same colour frame, on the graph's clock, in millimetres.

The camera and the segmentation model publish on their own; a pair is made when labels arrive
whose stamp lies within `pair_tolerance_s` of a depth frame's (the depth aligned to colour
carries its frameset's stamp, the labels the colour frame's), and both are then stamped with the
depth's. Depth and labels of one pair must be of one size. Frames come out at most
`frame_rate_hz` often, within the pairing tolerance (perception's work per frame is the cost,
not the camera's rate).

The graph's depth is 16UC1 millimetres (`GRAPH_DEPTH_SCALE` m per unit); a camera of another
depth unit is rescaled, values beyond 16 bits are left out (0, no return).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

GRAPH_DEPTH_SCALE = 0.001  # metres per unit of the graph's 16UC1 depth (perception.yaml's)
KEPT_FRAMES = 10  # depth frames waiting for their labels (a third of a second at 30 fps)


@dataclass(frozen=True)
class FramePair:
    stamp: float  # the camera's stamp (s, the camera's clock)
    frame_id: str
    depth: np.ndarray  # (H, W) uint16, GRAPH_DEPTH_SCALE m per unit
    labels: np.ndarray  # (H, W) uint8


def graph_depth(depth: np.ndarray, depth_scale: float) -> np.ndarray:
    """A camera's 16-bit depth of `depth_scale` metres per unit in the graph's millimetres."""
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"depth: expected a 2-D image, got shape {depth.shape}")
    if abs(depth_scale - GRAPH_DEPTH_SCALE) < 1e-12:
        return depth.astype(np.uint16, copy=True)
    units = np.round(depth.astype(np.float64) * (depth_scale / GRAPH_DEPTH_SCALE))
    units[units > np.iinfo(np.uint16).max] = 0  # beyond the graph's range: no return
    return units.astype(np.uint16)


class FramePairing:
    def __init__(self, pair_tolerance_s: float, frame_rate_hz: float) -> None:
        self.tolerance = float(pair_tolerance_s)
        self.period = 1.0 / frame_rate_hz if frame_rate_hz > 0 else 0.0
        self._depth: deque[tuple[float, str, np.ndarray]] = deque(maxlen=KEPT_FRAMES)
        self._last_out = -np.inf

    def add_depth(self, stamp: float, frame_id: str, depth: np.ndarray) -> None:
        """A depth frame (graph units, graph_depth) waiting for its labels."""
        self._depth.append((float(stamp), frame_id, depth))

    def add_labels(self, stamp: float, frame_id: str, labels: np.ndarray) -> FramePair | None:
        """The pair these labels make with a waiting depth frame, or None: no depth frame close
        enough in time (yet, or any more), or one within the frame period of the last pair.
        ValueError for labels of another size or frame than their depth frame's."""
        stamp = float(stamp)
        best = min(self._depth, key=lambda d: abs(d[0] - stamp), default=None)
        if best is None or abs(best[0] - stamp) > self.tolerance:
            return None
        depth_stamp, depth_frame, depth = best
        if labels.shape != depth.shape:
            raise ValueError(
                f"labels of {labels.shape[1]}x{labels.shape[0]} for a depth frame of "
                f"{depth.shape[1]}x{depth.shape[0]}"
            )
        if frame_id != depth_frame:
            raise ValueError(f"labels in frame '{frame_id}', the depth in '{depth_frame}'")
        # this depth frame and the older ones are done with
        while self._depth and self._depth[0][0] <= depth_stamp:
            self._depth.popleft()
        # at most one pair a period, give or take the pairing's tolerance (a 30 fps camera's
        # third frame comes 0.0999 s after the first: it is the next of a 10 Hz stream)
        if depth_stamp - self._last_out < self.period - self.tolerance - 1e-9:
            return None
        self._last_out = depth_stamp
        return FramePair(depth_stamp, depth_frame, depth, np.asarray(labels, dtype=np.uint8))


__all__ = ["GRAPH_DEPTH_SCALE", "FramePair", "FramePairing", "graph_depth"]
