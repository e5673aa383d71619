"""Object-centric motion primitives: joint trajectories for transit, pick, transfer and place,
built from IK, OMPL motions and the generators' object-centric trajectories."""

from svip.primitives.trajectories import (
    PrimitiveError,
    axis_approach_path,
    back_off_trajectory,
    cartesian_path,
    joined_carry,
    joined_timing,
    level_turn_poses,
    pick_trajectory,
    place_trajectory,
    timed,
)

__all__ = [
    "PrimitiveError",
    "axis_approach_path",
    "back_off_trajectory",
    "cartesian_path",
    "joined_carry",
    "joined_timing",
    "level_turn_poses",
    "pick_trajectory",
    "place_trajectory",
    "timed",
]
