"""svip.seeds: the samplers' seeds, whole numbers 0..2^53 - 1 (seed * 1000 + batch fits int64)."""

from __future__ import annotations

import numpy as np
import pytest

from svip.seeds import MAX_SEED, check_seed


def test_seeds_are_whole_numbers_in_range() -> None:
    assert check_seed(0) == 0 and check_seed(np.int64(7)) == 7 and check_seed(MAX_SEED) == MAX_SEED
    assert MAX_SEED * 1000 + 999 < 2**63  # the streams' batch seeds still fit torch's int64
    for bad in (-1, MAX_SEED + 1, 2**63 - 1):
        with pytest.raises(ValueError, match=r"seed must be in 0\.\."):
            check_seed(bad)
    for bad in (1.5, True, "3"):
        with pytest.raises(ValueError, match="whole number"):
            check_seed(bad)
