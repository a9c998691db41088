<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>aofc_rig</name>
  <version>0.1.0</version>
  <description>The emulated rig as a ROS 2 graph: graph runs, operator verbs, bench, and the rig command.</description>
  <maintainer email="rig@example.com">AOFC rig developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rig_common</exec_depend>
  <exec_depend>rig_bag</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>pendulum_sim</exec_depend>
  <exec_depend>aofc_controller</exec_depend>
  <exec_depend>rig_controllers</exec_depend>
  <exec_depend>reference_gen</exec_depend>
  <exec_depend>aofc_experiments</exec_depend>
  <exec_depend>rig_foxglove</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-playwright-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
