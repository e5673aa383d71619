"""Starting a node graph: each node its own OS process, supervised (no ROS import here)."""

from svip.launch.spec import GraphSpec, LaunchError, NodeSpec, load_graph
from svip.launch.supervisor import Supervisor

__all__ = ["GraphSpec", "LaunchError", "NodeSpec", "Supervisor", "load_graph"]
