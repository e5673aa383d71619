"""Seeds of the samplers (the planner's streams, the policies): whole numbers 0..2^53 - 1. The
streams seed each batch with seed * 1000 + batch, which must still fit torch's int64 (a seed of
2^62 overflowed it: "Overflow when unpacking long long"); numpy takes no negative seed."""

from __future__ import annotations

import numpy as np

MAX_SEED = 2**53 - 1


def check_seed(seed: object, what: str = "seed") -> int:
    """`seed` as an int; ValueError naming `what` unless it is a whole number in 0..MAX_SEED."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"{what} must be a whole number, got {seed!r}")
    if not 0 <= int(seed) <= MAX_SEED:
        raise ValueError(f"{what} must be in 0..{MAX_SEED}, got {seed}")
    return int(seed)
