<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>heeltoe_walk</name>
  <version>0.1.0</version>
  <description>heeltoe walk orchestration: start the three nodes, wait until ready, reset, walk, record, summarise (walk.py is its command line); the in-process closed loop (episode, no ROS)</description>
  <maintainer email="heeltoe@example.com">heeltoe developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>
  <depend>rclpy</depend>
  <depend>heeltoe_msgs_py</depend>
  <depend>heeltoe_planner</depend>
  <depend>heeltoe_controller</depend>
  <depend>heeltoe_sim</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- pybullet (the in-process walk's default backend) comes from PyPI through heeltoe_sim; see requirements.txt -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
