"""SViP core: sequencing bimanual visuomotor policies with object-centric motion primitives.

This package imports no ROS. The ROS 2 packages (svip_sim_bridge, svip_perception, svip_policy,
svip_planner) are thin shells over it.
"""

__version__ = "0.1.0"
