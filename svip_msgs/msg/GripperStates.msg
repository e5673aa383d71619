std_msgs/Header header
GripperState[] grippers
