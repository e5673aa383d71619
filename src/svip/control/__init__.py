"""Joint-space commands for the arms: timed trajectories and the command multiplexer."""

from svip.control.mux import CommandMux
from svip.control.trajectory import JointTrajectory

__all__ = ["CommandMux", "JointTrajectory"]
