"""How much of an object's outline is hidden behind something nearer to the camera.

A partly hidden object (under a gripper, behind the other arm) gives a cloud whose centre and
extents are biased; the planner can tell such estimates from clean ones by this fraction.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import binary_dilation


def occluded_fraction(
    depth: np.ndarray,
    mask: np.ndarray,
    margin_m: float,
    occluders: np.ndarray | None = None,
    within: tuple[slice, slice] | None = None,
) -> float | None:
    """Fraction of the pixels just around `mask` that show a surface nearer than the object.

    A ring pixel counts as occluding when its depth is valid and smaller than the object's
    nearest depth minus `margin_m`, or when it is in `occluders` (pixels of the arms and
    grippers: where a segmenter's mask ends on a gripper, the object may go on under its
    fingers at the same depth); ring pixels outside the image count as occluding (the object
    is cut by the image border). None when the mask is empty.

    `within` (a window of the image: row and column slices with steps of 1) says that every
    pixel of the object lies in it; `mask` is then the window's (a frame's object is found in
    its bounding box, not in the whole image, and the rest is as with the whole mask).
    """
    window = depth[within] if within is not None else depth
    if mask.shape != window.shape:
        raise ValueError(f"mask shape {mask.shape} differs from depth {window.shape}")
    rows, cols = np.nonzero(mask)
    if len(rows) == 0:
        return None
    top, left = (within[0].start or 0, within[1].start or 0) if within is not None else (0, 0)
    rows, cols = rows + top, cols + left
    # Work on the mask's bounding box with a one-pixel frame (padded beyond the image).
    r0, r1, c0, c1 = rows.min() - 1, rows.max() + 2, cols.min() - 1, cols.max() + 2
    pad = ((max(0, -r0), max(0, r1 - depth.shape[0])), (max(0, -c0), max(0, c1 - depth.shape[1])))
    crop = (slice(max(r0, 0), min(r1, depth.shape[0])), slice(max(c0, 0), min(c1, depth.shape[1])))
    outside = np.pad(np.zeros(depth[crop].shape, bool), pad, constant_values=True)
    if occluders is not None:
        outside |= np.pad(np.asarray(occluders, bool)[crop], pad, constant_values=False)
    # the mask's pixels in the crop (the crop may reach a pixel past the window: not the mask's)
    cut = np.zeros(depth[crop].shape, bool)
    cut[rows - crop[0].start, cols - crop[1].start] = True
    sub_mask = np.pad(cut, pad, constant_values=False)
    sub_depth = np.pad(depth[crop], pad, constant_values=0.0)
    ring = binary_dilation(sub_mask) & ~sub_mask
    nearest = float(sub_depth[sub_mask & (sub_depth > 0)].min(initial=np.inf))
    nearer = (sub_depth > 0) & (sub_depth < nearest - margin_m)
    return float((ring & (nearer | outside)).sum() / ring.sum())
