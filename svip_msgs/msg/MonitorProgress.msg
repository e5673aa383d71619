# What the scene graph monitor has consumed, published after every input it handles (a
# lock-stepped bag replay waits on it before sending the next step).
# header.stamp: time of the last observation built (one per joint state).
std_msgs/Header header
# Observations built since the monitor started.
uint64 observations
# Sequence number of the current scene graph (increments on every change of structure).
uint32 sequence
# Stamps of the latest message received on each input topic.
builtin_interfaces/Time last_joint_state
builtin_interfaces/Time last_objects
builtin_interfaces/Time last_cloud
# Times the builder was reset because time went backwards (a new episode or a cell reset).
uint32 resets
