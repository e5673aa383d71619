"""Teaching by teleoperation: an operator's key presses drive the cell's grippers in Cartesian
steps through IK, and the episode is recorded as the scripted demonstrations are."""
