<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swarm_central</name>
  <version>0.1.0</version>
  <description>The Phase 1 central controller of the unit-load transport swarm: fuses every agent's scan, fits the first virtual circle, packs and assigns goals (Eqs. 7-12), waits for the formation, loads the object and designates the Phase 2 master at random (seeded), then steps back.</description>
  <maintainer email="maintainers@swarm-transport.dev">swarm-transport maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>swarm_msgs</exec_depend>
  <exec_depend>swarm_core</exec_depend>
  <exec_depend>swarm_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
