# An object-centric trajectory tau_o: gripper poses in the frame of object `object`.
string object
string gripper
geometry_msgs/Pose[] poses
