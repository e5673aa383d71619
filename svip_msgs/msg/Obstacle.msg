# An object that is not manipulated by a skill: position p and shape feature nu.
string name
geometry_msgs/Point position
float64[] shape_feature
