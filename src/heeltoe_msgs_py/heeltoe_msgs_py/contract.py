"""The product contract (``shared/design/interfaces.md``) as code: names every node uses.

Pure Python (no rclpy): topic names, message types, QoS descriptions, frames, joint names
(the robot model's, :mod:`heeltoe_model.joints`, part of the contract), node names.
:mod:`heeltoe_msgs_py.base_node` turns the QoS descriptions into rclpy profiles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from heeltoe_model.joints import (  # noqa: F401 - the contract's joint and frame names are the model's
    JOINT_NAMES,
    LEFT_JOINT_SLICE,
    LEG_FRAMES,
    LEG_JOINTS,
    RIGHT_JOINT_SLICE,
    SIDES,
)

# ---- joints and frames (the joint and leg frame names are the robot model's) -----------
FRAME_ODOM: Final = "odom"
FRAME_BASE: Final = "base_link"
FRAMES: Final[tuple[str, ...]] = (FRAME_ODOM, FRAME_BASE) + tuple(
    s + f for s in SIDES for f in LEG_FRAMES
)
ANKLE_FRAMES: Final = {"l_": "l_ankle", "r_": "r_ankle"}

# ---- nodes ------------------------------------------------------------------------------
NODE_PLANNER: Final = "heeltoe_planner"
NODE_CONTROLLER: Final = "heeltoe_controller"
NODE_SIM: Final = "heeltoe_sim"

# ---- QoS --------------------------------------------------------------------------------


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile by name, independent of rclpy."""

    name: str
    reliable: bool
    transient_local: bool
    depth: int


QOS_LATCHED: Final = QosSpec("latched", reliable=True, transient_local=True, depth=1)
QOS_STATE: Final = QosSpec("state", reliable=True, transient_local=False, depth=10)
QOS_CLOCK: Final = QosSpec("clock", reliable=False, transient_local=False, depth=1)
"""rclpy's ``qos_profile_clock`` is best effort, keep last 1 -- what ``use_sim_time`` subscribes with."""


@dataclass(frozen=True)
class TopicSpec:
    name: str
    msg_type: str  # "pkg/msg/Type"
    qos: QosSpec
    frame_id: str | None = None


# planner -> controller / viewers
TOPIC_PLAN_JOINT_TRAJECTORY: Final = TopicSpec(
    "/heeltoe_planner/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", QOS_LATCHED
)
TOPIC_PLAN_ZMP: Final = TopicSpec("/heeltoe_planner/zmp_reference", "nav_msgs/msg/Path", QOS_LATCHED, FRAME_ODOM)
TOPIC_PLAN_COM: Final = TopicSpec("/heeltoe_planner/com_reference", "nav_msgs/msg/Path", QOS_LATCHED, FRAME_ODOM)
TOPIC_PLAN_FOOTSTEPS: Final = TopicSpec(
    "/heeltoe_planner/footsteps", "visualization_msgs/msg/MarkerArray", QOS_LATCHED, FRAME_ODOM
)
# sim -> controller
TOPIC_JOINT_STATES: Final = TopicSpec("/joint_states", "sensor_msgs/msg/JointState", QOS_STATE)
TOPIC_L_ANKLE_FT: Final = TopicSpec("/l_ankle_ft/wrench", "geometry_msgs/msg/WrenchStamped", QOS_STATE, "l_ankle")
TOPIC_R_ANKLE_FT: Final = TopicSpec("/r_ankle_ft/wrench", "geometry_msgs/msg/WrenchStamped", QOS_STATE, "r_ankle")
TOPIC_IMU: Final = TopicSpec("/imu/data", "sensor_msgs/msg/Imu", QOS_STATE, FRAME_BASE)
TOPIC_ODOM: Final = TopicSpec("/heeltoe_sim/odom", "nav_msgs/msg/Odometry", QOS_STATE, FRAME_ODOM)
TOPIC_CLOCK: Final = TopicSpec("/clock", "rosgraph_msgs/msg/Clock", QOS_CLOCK)
TOPIC_PUSH: Final = TopicSpec("/heeltoe_sim/push", "geometry_msgs/msg/WrenchStamped", QOS_STATE, FRAME_BASE)
# controller -> sim / viewers
TOPIC_JOINT_COMMANDS: Final = TopicSpec("/joint_commands", "sensor_msgs/msg/JointState", QOS_STATE)
TOPIC_ZMP_MEASURED: Final = TopicSpec(
    "/heeltoe_controller/zmp_measured", "geometry_msgs/msg/PointStamped", QOS_STATE, FRAME_ODOM
)
TOPIC_ZMP_REFERENCE: Final = TopicSpec(
    "/heeltoe_controller/zmp_reference", "geometry_msgs/msg/PointStamped", QOS_STATE, FRAME_ODOM
)
TOPIC_DIAGNOSTICS: Final = TopicSpec("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QOS_STATE)
# anyone -> planner (issue #14; not in ALL_TOPICS: nothing records or must publish it)
TOPIC_GOAL_POSE: Final = TopicSpec("/goal_pose", "geometry_msgs/msg/PoseStamped", QOS_STATE, FRAME_ODOM)
# anyone -> planner (issue #14): velocity command in base_link (TwistStamped; the planner's
# cmd_vel_stamped:=false takes geometry_msgs/Twist); not in ALL_TOPICS either
TOPIC_CMD_VEL: Final = TopicSpec("/cmd_vel", "geometry_msgs/msg/TwistStamped", QOS_STATE, FRAME_BASE)
# controller -> planner (issue #15, push recovery by stepping): move the next free footstep by
# point.x, point.y [m] (odom), measured at header.stamp (sim time); not in ALL_TOPICS (sent only
# when the capture point leaves what the plan absorbs)
TOPIC_STEP_REQUEST: Final = TopicSpec(
    "/heeltoe_controller/step_request", "geometry_msgs/msg/PointStamped", QOS_STATE, FRAME_ODOM
)
# the controller's trunk state estimate (heeltoe_controller.estimator), odom -> base_link
TOPIC_CONTROLLER_ODOM: Final = TopicSpec("/heeltoe_controller/odom", "nav_msgs/msg/Odometry", QOS_STATE, FRAME_ODOM)

ALL_TOPICS: Final[tuple[TopicSpec, ...]] = (
    TOPIC_PLAN_JOINT_TRAJECTORY,
    TOPIC_PLAN_ZMP,
    TOPIC_PLAN_COM,
    TOPIC_PLAN_FOOTSTEPS,
    TOPIC_JOINT_STATES,
    TOPIC_L_ANKLE_FT,
    TOPIC_R_ANKLE_FT,
    TOPIC_IMU,
    TOPIC_ODOM,
    TOPIC_CLOCK,
    TOPIC_PUSH,
    TOPIC_JOINT_COMMANDS,
    TOPIC_ZMP_MEASURED,
    TOPIC_ZMP_REFERENCE,
    TOPIC_DIAGNOSTICS,
    TOPIC_CONTROLLER_ODOM,
)

# what the recorder writes (walk.mcap): every contract topic plus the commands to the planner
# (velocity commands, goal poses, the controller's step requests), which a walk need not have
RECORDED_TOPICS: Final[tuple[TopicSpec, ...]] = (*ALL_TOPICS, TOPIC_GOAL_POSE, TOPIC_CMD_VEL, TOPIC_STEP_REQUEST)

# ---- services (std_srvs/srv/Trigger) -------------------------------------------------
SERVICE_START: Final = "/heeltoe_controller/start"
SERVICE_RESET: Final = "/heeltoe_sim/reset"

# ---- controller states reported in /diagnostics ----------------------------------------
CONTROLLER_STATES: Final = ("IDLE", "WALKING", "DONE", "FAULT", "FALLEN")
