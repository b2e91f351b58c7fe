cmake_minimum_required(VERSION 3.8)
project(maddpg_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/OtherAgent.msg"
  "msg/AgentObservation.msg"
  "msg/AgentObservationBatch.msg"
  "msg/CommandBatch.msg"
  "msg/Transition.msg"
  "msg/TransitionBatch.msg"
  "msg/Episode.msg"
  "msg/PolicyWeights.msg"
  "msg/TrainingStatus.msg"
  "msg/SimulatorStatus.msg"
  "srv/Step.srv"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
