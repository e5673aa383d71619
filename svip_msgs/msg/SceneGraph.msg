# A scene graph Gr(s_t) as maintained by the scene graph monitor.
std_msgs/Header header
# Increments on every change of the graph's discrete structure (its contact mode).
uint32 sequence
SceneGraphNode[] nodes
SceneGraphEdge[] edges
