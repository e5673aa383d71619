"""ROS 2 plumbing shared by the svip_* node packages: node start-up, parameters, QoS and the
message conversions (the one place where ROS messages meet the core's types)."""
