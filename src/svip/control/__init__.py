"""Joint-space commands for the arms: timed trajectories and the command multiplexer."""

from svip.control.mux import ARM_SLICES, CommandMux
from svip.control.trajectory import JointTrajectory

__all__ = ["ARM_SLICES", "CommandMux", "JointTrajectory"]
