# tf2_msgs/msg/TFMessage as ROS 2 Jazzy defines it, for the test venv only: the Jazzy
# wheels on PyPI lack tf2_msgs, and the interop suite reads /tf and /tf_static from rclpy.
# (Its services and actions are left out: nothing here uses them.) A ROS 2 install has
# the real package; COLCON_IGNORE keeps colcon from building this one beside it.
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
