"""SViP: the real ALOHA cell's driver adapter (ROS 2 node over svip.real_cell)."""
