<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>heeltoe_model</name>
  <version>0.1.0</version>
  <description>heeltoe robot model, ROS-free (no rclpy, no messages): robot description and URDF, rotations, kinematics, whole-body ZMP, leg IK, support geometry, footsteps, walk parameters</description>
  <maintainer email="heeltoe@example.com">heeltoe developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- robot.default_robot_config_path falls back to this package's share directory -->
  <exec_depend>ament_index_python</exec_depend>
  <!-- pin (Pinocchio) comes from PyPI; see requirements.txt -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
