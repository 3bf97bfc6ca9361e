cmake_minimum_required(VERSION 3.8)
project(swarm_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/VirtualRegion.msg"
  "msg/GoalAssignment.msg"
  "msg/MasterDesignation.msg"
  "msg/MissionStatus.msg"
  "msg/ObjectState.msg"
  "msg/ObstacleMap.msg"
  "msg/StepAck.msg"
  "msg/ObjectLoad.msg"
  "msg/Rejection.msg"
  "msg/CommandTrajectory.msg"
  "msg/PathKnot.msg"
  "msg/AgentGoal.msg"
  "msg/NeighbourFlood.msg"
  "msg/ConsensusState.msg"
  "msg/AgentDecision.msg"
  "msg/AgentBatch.msg"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

# ROS 2 wheels from PyPI export the include directories of the machine they were built on
# (for example /opt/python/cp311-cp311/include/python3.11). CMake refuses imported targets whose
# INTERFACE_INCLUDE_DIRECTORIES name a path that does not exist, so drop exactly those paths.
# On a stock Jazzy install every exported path exists and this loop changes nothing.
function(swarm_msgs_repair_imported_include_dirs)
  get_property(_targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(_target IN LISTS _targets)
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_kept "")
    set(_changed FALSE)
    foreach(_dir IN LISTS _dirs)
      if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
        list(APPEND _kept "${_dir}")
      else()
        set(_changed TRUE)
        message(STATUS "swarm_msgs: dropping non-existent include dir '${_dir}' of ${_target}")
      endif()
    endforeach()
    if(_changed)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    endif()
  endforeach()
endfunction()
swarm_msgs_repair_imported_include_dirs()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
