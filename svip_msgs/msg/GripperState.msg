# A gripper as seen by perception: its centre p_H and its opening.
std_msgs/Header header
string name
geometry_msgs/Point position
# Normalized opening, 0 (closed) .. 1 (open).
float64 opening
