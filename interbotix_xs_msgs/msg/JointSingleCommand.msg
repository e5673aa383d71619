# One command for one named joint (the gripper: "gripper"), read in that joint's operating mode:
# in position mode, the gripper motor's angle in radians.
string name
float32 cmd
