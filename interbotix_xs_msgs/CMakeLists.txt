# The two joint-command messages of the Interbotix X-Series driver (interbotix_xs_sdk), under
# the driver's own package and type names, so that the real cell's adapter (svip_real_cell)
# speaks the driver's wire types. Only these two: the adapter takes the driver's joint states
# as sensor_msgs/JointState and needs nothing else of it. Built by scripts/setup.sh where no
# interbotix_xs_msgs is installed (on the real cell, Interbotix's own package is used instead).
cmake_minimum_required(VERSION 3.16)
project(interbotix_xs_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  msg/JointGroupCommand.msg
  msg/JointSingleCommand.msg
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
