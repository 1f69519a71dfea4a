"""The controller's five sensor topics from their CDR bytes, ROS-free (issue #13: the lockstep's hot path).

The node takes ``/joint_states``, both ankle wrenches, ``/imu/data`` and ``/heeltoe_sim/odom`` as
bytes (a ``raw`` subscription on its lean loop, :mod:`heeltoe_msgs_py.lean_loop`); this decodes
them with :mod:`heeltoe_msgs_py.sensor_wire` into the samples the rclpy path gave
(:mod:`heeltoe_msgs_py.samples`), with the same validation: a malformed message raises
:class:`heeltoe_msgs_py.types.MessageError` (the node drops and counts it).
"""

from __future__ import annotations

from typing import Any

from heeltoe_msgs_py import contract as c
from heeltoe_msgs_py import sensor_wire as sw
from heeltoe_msgs_py.lockstep import Stamp, parse_episode

FT_FRAMES = {ft.name: ft.frame_id for ft in (c.TOPIC_L_ANKLE_FT, c.TOPIC_R_ANKLE_FT)}


def decode_sensor(topic: str, data: bytes) -> tuple[Any, Stamp, str | None]:
    """A sensor topic's CDR bytes: (sample, header stamp, episode tag -- ``/joint_states``' frame_id, else None)."""
    if topic == c.TOPIC_JOINT_STATES.name:
        js, stamp, frame = sw.joint_state_from(data, c.JOINT_NAMES)
        return js, Stamp(*stamp), parse_episode(frame)
    if topic in FT_FRAMES:
        ft, stamp = sw.wrench_from(data, FT_FRAMES[topic])
        return ft, Stamp(*stamp), None
    if topic == c.TOPIC_IMU.name:
        imu, stamp = sw.imu_from(data)
        return imu, Stamp(*stamp), None
    if topic == c.TOPIC_ODOM.name:
        odom, stamp = sw.odometry_from(data)
        return odom, Stamp(*stamp), None
    raise ValueError(f"{topic} is not a sensor topic of the controller")
