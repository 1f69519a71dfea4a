"""Lockstep message cost (issue #13 speed): rclpy objects vs :mod:`heeltoe_msgs_py.sensor_wire` bytes.

Per message of the lockstep tick, in µs of CPU per call (:func:`_pair`):

* ``wire.encode.<msg>.objects_us``: build the message with :mod:`heeltoe_msgs_py.conversions` and
  ``rclpy.serialization.serialize_message`` it (what ``Publisher.publish(msg)`` pays on top of
  the middleware); ``wire.encode.<msg>.bytes_us``: the ``sensor_wire`` encoder;
  ``wire.encode.observation_*`` the sim's six messages of one tick together.
* ``wire.decode.<msg>.objects_us``: ``deserialize_message`` + the ``*_to_arrays`` conversion (what
  a subscription callback pays); ``wire.decode.<msg>.bytes_us``: the ``sensor_wire`` decoder of
  the same bytes; ``wire.decode.joint_state.rclpy_bytes_us`` the decoder of a JointState as rclpy
  serializes it (its padding bytes are not zero: the names are compared one by one).
* ``wire.*.speedup``: objects / bytes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

N = 1000
ROUNDS = 9


def _pair(fa: Callable[[], Any], fb: Callable[[], Any]) -> tuple[float, float]:
    """µs per call of fa and fb: the CPU time of the thread (``time.thread_time``: without the
    preemption of the shared machine), best of ``ROUNDS`` rounds of ``N`` calls, taken in turns."""
    best = [float("inf"), float("inf")]
    for _ in range(ROUNDS):
        for k, fn in enumerate((fa, fb)):
            t0 = time.thread_time()
            for _ in range(N):
                fn()
            best[k] = min(best[k], (time.thread_time() - t0) / N)
    return round(best[0] * 1e6, 2), round(best[1] * 1e6, 2)


def _observation() -> Any:
    from heeltoe_msgs_py.types import Observation, Wrench

    rng = np.random.default_rng(0)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    r: Callable[[int], np.ndarray] = lambda n: rng.normal(size=n)
    return Observation(12.345, r(12), r(12), r(12), Wrench(r(3), r(3)), Wrench(r(3), r(3)), q, r(3), r(3),
                       r(3), q.copy(), r(3), r(3))


def _cases(obs: Any) -> dict[str, tuple[Callable[[], Any], Callable[[], Any]]]:
    """name -> (objects encoder, bytes encoder) of the same message."""
    from rclpy.serialization import serialize_message as ser

    from heeltoe_msgs_py import conversions as cv
    from heeltoe_msgs_py import sensor_wire as sw
    from heeltoe_msgs_py.contract import FRAME_BASE

    t, frames = obs.t, ("l_ankle", "r_ankle")
    sec, ns = cv.sec_to_stamp(t).sec, cv.sec_to_stamp(t).nanosec
    p = np.array([0.01, -0.02, 0.0])

    def js_obj() -> bytes:
        m = cv.arrays_to_joint_state(t, obs.q, obs.dq, obs.tau)
        m.header.frame_id = "3"
        return ser(m)

    return {
        "joint_state": (js_obj, lambda: sw.joint_state_payload(t, obs.q, obs.dq, obs.tau, frame_id="3")),
        "wrench": (lambda: ser(cv.arrays_to_wrench(t, obs.wrench_l.force, obs.wrench_l.torque, frames[0])),
                   lambda: sw.wrench_payload(t, obs.wrench_l.force, obs.wrench_l.torque, frames[0])),
        "imu": (lambda: ser(cv.arrays_to_imu(t, obs.imu_orientation, obs.imu_angular_velocity, obs.imu_linear_acceleration,
                                             FRAME_BASE)),
                lambda: sw.imu_payload(t, obs.imu_orientation, obs.imu_angular_velocity, obs.imu_linear_acceleration)),
        "odometry": (lambda: ser(cv.arrays_to_odometry(t, obs.base_position, obs.base_orientation, obs.base_linear_velocity,
                                                       obs.base_angular_velocity)),
                     lambda: sw.odometry_payload(t, obs.base_position, obs.base_orientation, obs.base_linear_velocity,
                                                 obs.base_angular_velocity)),
        "joint_command": (lambda: ser(cv.joint_command_message(cv.sec_to_stamp(t), "3", obs.q, obs.dq)),
                          lambda: sw.joint_command_payload(sec, ns, "3", obs.q, obs.dq)),
        "point_stamped": (lambda: ser(cv.point_stamped(t, p)), lambda: sw.point_stamped_payload(t, p)),
        "observation": (lambda: [ser(m) for m in cv.observation_messages(obs, cv.sec_to_stamp(t), "3", frames)],
                        lambda: sw.observation_payloads(obs, sec, ns, "3", frames)),
    }


def _decoders() -> dict[str, tuple[Any, Callable[[bytes], Any], Callable[[bytes], Any]]]:
    """name -> (message type, objects decoder, bytes decoder)."""
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, JointState

    from heeltoe_msgs_py import conversions as cv
    from heeltoe_msgs_py import sensor_wire as sw

    return {
        "joint_state": (JointState, cv.joint_state_to_arrays, sw.joint_state_from),
        "wrench": (WrenchStamped, lambda m: cv.wrench_to_arrays(m, "l_ankle"), lambda b: sw.wrench_from(b, "l_ankle")),
        "imu": (Imu, cv.imu_to_arrays, sw.imu_from),
        "odometry": (Odometry, cv.odometry_to_arrays, sw.odometry_from),
    }


def run() -> dict[str, float]:
    from rclpy.serialization import deserialize_message as des

    obs = _observation()
    out: dict[str, float] = {}
    cases = _cases(obs)
    for name, (objects, wire) in cases.items():
        a, b = _pair(objects, wire)
        out[f"wire.encode.{name}.objects_us"], out[f"wire.encode.{name}.bytes_us"] = a, b
        out[f"wire.encode.{name}.speedup"] = round(a / b, 1)
    for name, (msg_type, to_arrays, wire_from) in _decoders().items():
        data = cases[name][1]()
        a, b = _pair(lambda d=data, T=msg_type, f=to_arrays: f(des(d, T)),  # type: ignore[misc]
                     lambda d=data, f=wire_from: f(d))  # type: ignore[misc]
        out[f"wire.decode.{name}.objects_us"], out[f"wire.decode.{name}.bytes_us"] = a, b
        out[f"wire.decode.{name}.speedup"] = round(a / b, 1)
    # a JointState as rclpy serializes it (its padding not zeroed)
    from rclpy.serialization import serialize_message as ser

    from heeltoe_msgs_py import conversions as cv
    from heeltoe_msgs_py import sensor_wire as sw

    data = ser(cv.arrays_to_joint_state(obs.t, obs.q, obs.dq, obs.tau))
    out["wire.decode.joint_state.rclpy_bytes_us"] = _pair(lambda: sw.joint_state_from(data), lambda: None)[0]
    return out


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key} = {value:.6g}")
