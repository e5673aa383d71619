# An object as seen by perception: its centre p_O and the extent of its cloud.
std_msgs/Header header
string name
geometry_msgs/Point position
# Half-extents of the object's box, metres: along its principal axis (yaw), across it in xy, and z.
geometry_msgs/Vector3 half_extents
# Yaw of the cloud's principal axis about world z, radians, in (-pi/2, pi/2] (0 when undetermined).
float64 yaw
uint32 num_points
