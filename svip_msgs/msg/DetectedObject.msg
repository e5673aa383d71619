# An object as seen by perception: its centre p_O and the extent of its cloud.
std_msgs/Header header
string name
geometry_msgs/Point position
# Axis-aligned half-extents of the object's cloud, metres.
geometry_msgs/Vector3 half_extents
# Yaw of the cloud's principal axis about world z, radians (0 when undetermined).
float64 yaw
uint32 num_points
