"""heeltoe_msgs_py: the contract (topics, QoS, frames, joints) and the numpy <-> message
conversions shared by every heeltoe node (the robot model is :mod:`heeltoe_model`)."""

from heeltoe_msgs_py.contract import JOINT_NAMES  # noqa: F401

__version__ = "0.1.0"
