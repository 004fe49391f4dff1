<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swarm_teleop_core</name>
  <version>0.1.0</version>
  <description>Pure numpy core of connectivity-preserving swarm teleoperation over a tree: scenario, graph, law, Theorem 1 design, metrics.</description>
  <maintainer email="swarm-teleop@example.org">Swarm teleoperation maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
