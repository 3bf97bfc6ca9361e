<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swarm_ros</name>
  <version>0.1.0</version>
  <description>The ROS glue every node of the unit-load transport swarm shares: numpy/message conversions and CDR fast paths, the QoS profiles, the topic names, mission parameters and the node main, the first-volatile-output match gate and the step caches.</description>
  <maintainer email="maintainers@swarm-transport.dev">swarm-transport maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>swarm_msgs</exec_depend>
  <exec_depend>swarm_core</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
