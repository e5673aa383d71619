<?xml version="1.0"?>
<package format="3">
  <name>svip_real_cell</name>
  <version>0.1.0</version>
  <description>SViP: the real ALOHA cell's adapter, the Interbotix arm drivers and the RealSense camera mapped onto the node graph's interfaces.</description>
  <maintainer email="svip@example.org">SViP developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>interbotix_xs_msgs</exec_depend>
  <exec_depend>svip_msgs</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
