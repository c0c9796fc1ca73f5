cmake_minimum_required(VERSION 3.16)
project(dp_interfaces C CXX)

if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()

# The ROS wheels install every library flat into <prefix>/lib. Give the
# generated libraries and the Python extension modules an RPATH to it, so they
# resolve their dependencies without LD_LIBRARY_PATH. Extension modules live in
# <prefix>/lib/pythonX.Y/site-packages/dp_interfaces/, hence the $ORIGIN hops.
set(CMAKE_INSTALL_RPATH "$ORIGIN;$ORIGIN/../../..")
set(CMAKE_BUILD_WITH_INSTALL_RPATH OFF)
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ThrusterCommand.msg"
  "msg/AllocationStatus.msg"
  "msg/ThrusterHealth.msg"
  "msg/ControllerStatus.msg"
  "msg/FaultDetectorStatus.msg"
  "msg/SensorSync.msg"
  "msg/SetpointResult.msg"
  "srv/SetThrusterFault.srv"
  "srv/SetAllocatorConfig.srv"
  "srv/RunUntil.srv"
  "action/GoTo.action"
  DEPENDENCIES std_msgs geometry_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
