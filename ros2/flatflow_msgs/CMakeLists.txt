cmake_minimum_required(VERSION 3.8)
project(flatflow_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Clock.msg"
  "msg/Command.msg"
  "msg/ControllerDiag.msg"
  "msg/FlatState.msg"
  "msg/Hello.msg"
  "msg/Measurement.msg"
  "msg/RealtimeDiag.msg"
  "msg/RefPoint.msg"
  "msg/ReferenceWindow.msg"
  "msg/Report.msg"
  "msg/SeqStamp.msg"
  "msg/Timing.msg"
  "msg/TopicCount.msg"
  "msg/TopicRejections.msg"
  "msg/TrueState.msg"
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
