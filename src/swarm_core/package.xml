<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swarm_core</name>
  <version>0.1.0</version>
  <description>ROS-free algorithms of the cooperative unit-load transport swarm: sensing, Eq. 1 dynamics, circle fitting, triangle packing, goal assignment, Phase 2 update, fragility model, metrics and the headless mission.</description>
  <maintainer email="maintainers@swarm-transport.dev">swarm-transport maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
