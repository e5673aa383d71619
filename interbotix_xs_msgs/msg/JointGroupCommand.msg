# One command for every joint of a named joint group of the arm (the group "arm": waist,
# shoulder, elbow, forearm_roll, wrist_angle, wrist_rotate, in that order). The driver reads each
# number in the group's operating mode: in position mode, a joint angle in radians.
string name
float32[] cmd
