"""heeltoe_model: the robot model shared by planner, controller and simulator, ROS-free (numpy,
scipy, Pinocchio; no rclpy, no message packages): the robot description and its URDF, joint
names, rotations, kinematics and the whole-body ZMP, leg IK, finite differences, polygons,
footsteps and the walk parameters of thesis table 7.1."""

__version__ = "0.1.0"
