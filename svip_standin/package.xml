<?xml version="1.0"?>
<package format="3">
  <name>svip_standin</name>
  <version>0.1.0</version>
  <description>SViP, for testing only: the real ALOHA cell's drivers (Interbotix arms, RealSense camera, a segmentation model) stood in for by the MuJoCo cell, speaking their topics and types.</description>
  <maintainer email="svip@example.org">SViP developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>interbotix_xs_msgs</exec_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
