<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>robot_emulator</name>
  <version>0.1.0</version>
  <description>Emulated differential-drive robots (diff_drive_controller behaviour) and an emulated motion-capture system.</description>
  <maintainer email="swarm-teleop@example.org">Swarm teleoperation maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>swarm_teleop_core</exec_depend>
  <exec_depend>swarm_ros_common</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
