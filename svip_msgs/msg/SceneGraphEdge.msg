# One edge of a scene graph and the predicate it stands for, with its continuous values.
#   AtGrasp(h, o, g):          parent = gripper h, child = object o, pose = g (gripper pose in the object frame)
#   AtConf(h, q):              parent = region (table), child = gripper h, configuration = q (arm joints)
#   AtPose(o, p):              parent = table, child = object o, pose = p (object pose in the table frame, the world)
#   AtRelativePose(rho, o, p): parent = region rho, child = object o, pose = p (in rho's frame)
#   Contact(o1, o2):           parent = object o1, child = object o2 (names sorted), pose = o2 in o1's frame
string parent
string child
string predicate
geometry_msgs/Pose pose
float64[] configuration
