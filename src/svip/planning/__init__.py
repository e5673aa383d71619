"""Planning: the SViP TAMP planner (the focused loop, its streams, motion planning) over the
STRIPS skeleton search of svip.strips."""
