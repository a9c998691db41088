<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rig_controllers</name>
  <version>0.1.0</version>
  <description>The rig as a testbed for any controller: the controller interface, controllers found by name (entry-point group rig.controllers), a PID with anti-windup and a dead-zone inverse, and controller_node, which hosts any of them.</description>
  <maintainer email="rig@example.com">AOFC rig developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rig_common</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
