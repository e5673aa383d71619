# An object-centric trajectory tau_o of gripper `gripper` on object `object`: gripper-centre
# poses in the world frame, from the approach to the grasp (the generator's output placed on
# the object's current cloud).
string object
string gripper
geometry_msgs/Pose[] poses
