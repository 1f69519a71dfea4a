"""The controller's sensor topics from CDR bytes (heeltoe_controller.sensor_decode): the same
samples and stamps as the rclpy path, the episode tag of /joint_states, malformed bytes refused."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from heeltoe_controller.sensor_decode import decode_sensor
from heeltoe_msgs_py import contract as c
from heeltoe_msgs_py import conversions as cv
from heeltoe_msgs_py.lockstep import Stamp
from heeltoe_msgs_py.types import MessageError

T = 3.125


def _messages() -> dict[str, object]:
    js = cv.arrays_to_joint_state(T, np.linspace(-1, 1, 12), np.linspace(0, 2, 12), np.ones(12))
    js.header.frame_id = "episode:0000abcd-3"
    q = np.array([0.1, -0.2, 0.3, 0.9])
    q /= np.linalg.norm(q)
    return {
        c.TOPIC_JOINT_STATES.name: js,
        c.TOPIC_L_ANKLE_FT.name: cv.arrays_to_wrench(T, (1, 2, 3), (4, 5, 6), "l_ankle"),
        c.TOPIC_R_ANKLE_FT.name: cv.arrays_to_wrench(T, (1, 2, 300), (4, 5, 6), "r_ankle"),
        c.TOPIC_IMU.name: cv.arrays_to_imu(T, q, (0.1, 0.2, 0.3), (0.0, 0.0, 9.81)),
        c.TOPIC_ODOM.name: cv.arrays_to_odometry(T, (1.0, 2.0, 0.8), q, (0.3, 0.0, 0.0), (0.0, 0.0, 0.1)),
    }


READERS = {
    c.TOPIC_JOINT_STATES.name: lambda m: cv.joint_state_to_arrays(m, c.JOINT_NAMES),
    c.TOPIC_L_ANKLE_FT.name: lambda m: cv.wrench_to_arrays(m, "l_ankle"),
    c.TOPIC_R_ANKLE_FT.name: lambda m: cv.wrench_to_arrays(m, "r_ankle"),
    c.TOPIC_IMU.name: cv.imu_to_arrays,
    c.TOPIC_ODOM.name: cv.odometry_to_arrays,
}


@pytest.mark.parametrize("topic", list(READERS))
def test_each_sensor_topic_decodes_as_the_rclpy_path(topic: str) -> None:
    msg = _messages()[topic]
    sample, stamp, tag = decode_sensor(topic, serialize_message(msg))
    want = READERS[topic](msg)
    assert stamp == Stamp(msg.header.stamp.sec, msg.header.stamp.nanosec)  # type: ignore[attr-defined]
    assert tag == ("episode:0000abcd-3" if topic == c.TOPIC_JOINT_STATES.name else None)
    for field in want.__dataclass_fields__:
        a, b = getattr(sample, field), getattr(want, field)
        assert np.array_equal(a, b) if isinstance(b, np.ndarray) else a == b, field


def test_a_wrong_frame_or_truncated_bytes_are_message_errors_and_other_topics_are_refused() -> None:
    msgs = _messages()
    with pytest.raises(MessageError):  # the right foot's wrench on the left topic
        decode_sensor(c.TOPIC_L_ANKLE_FT.name, serialize_message(msgs[c.TOPIC_R_ANKLE_FT.name]))
    with pytest.raises(MessageError):
        decode_sensor(c.TOPIC_JOINT_STATES.name, serialize_message(msgs[c.TOPIC_JOINT_STATES.name])[:40])
    with pytest.raises(ValueError, match="not a sensor topic"):
        decode_sensor("/cmd_vel", b"")
