cmake_minimum_required(VERSION 3.16)
project(vision_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

# The PyPI wheels of std_msgs / geometry_msgs / builtin_interfaces export their
# `<pkg>__rosidl_generator_py` targets with the include directories of the machine that built the
# wheels (/opt/python/cp311-cp311/...). CMake refuses imported targets whose include directories
# do not exist, so point them at this interpreter's headers and numpy's.
include(cmake/fix_wheel_python_includes.cmake)
sdp_fix_wheel_python_includes(std_msgs geometry_msgs builtin_interfaces)

rosidl_generate_interfaces(${PROJECT_NAME}
  msg/Point2D.msg
  msg/Pose2D.msg
  msg/BoundingBox2D.msg
  msg/ObjectHypothesis.msg
  msg/ObjectHypothesisWithPose.msg
  msg/Detection2D.msg
  msg/Detection2DArray.msg
  msg/BoundingBox3D.msg
  msg/Detection3D.msg
  msg/Detection3DArray.msg
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
