"""heeltoe_msgs_py: the contract (topics, QoS, frames, joints), the robot model and
numpy <-> message conversions shared by every heeltoe node."""

from heeltoe_msgs_py.contract import JOINT_NAMES  # noqa: F401

__version__ = "0.1.0"
