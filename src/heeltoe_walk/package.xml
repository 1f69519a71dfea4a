<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>heeltoe_walk</name>
  <version>0.1.0</version>
  <description>heeltoe walks: start the three nodes, wait until ready, reset, walk, record (MCAP bag), analyse (metrics, report, GIF); walk.py is its command line; the in-process closed loop (episode, no ROS)</description>
  <maintainer email="heeltoe@example.com">heeltoe developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>
  <depend>rclpy</depend>
  <depend>heeltoe_model</depend>
  <depend>heeltoe_msgs_py</depend>
  <depend>heeltoe_planner</depend>
  <depend>heeltoe_controller</depend>
  <depend>heeltoe_sim</depend>
  <!-- the message packages of every recorded contract type (the bag writes their schemas) -->
  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>trajectory_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>rcl_interfaces</depend>
  <depend>rosgraph_msgs</depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rosidl_runtime_py</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <!-- mcap, mcap-ros2-support, pybullet (the GIF) and pin (Pinocchio: the foot kinematics of the
       metrics) come from PyPI; see requirements.txt -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
