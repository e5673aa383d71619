<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>interbotix_xs_msgs</name>
  <version>0.1.0</version>
  <description>SViP's wire-compatible subset of the Interbotix X-Series messages: JointGroupCommand and JointSingleCommand, with the driver's field names and types, for the real cell's adapter and its stand-in driver where Interbotix's own package is not installed.</description>
  <maintainer email="svip@example.org">SViP developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
