"""numpy <-> ROS message conversions, with validation: time, quaternions, the sensor and command
messages (joint states, wrenches, IMU, odometry, points, a tick's observation); the plan's
messages (joint trajectory, paths, footstep markers) are in :mod:`heeltoe_msgs_py.plan_messages`.

Every ``*_to_arrays`` function validates what it reads and raises :class:`MessageError` (one
error type, naming what is wrong) for a malformed message: length mismatch, NaN/inf, unknown,
missing or duplicated joint names, non-monotonic trajectory time.  Nodes catch it, drop the
message and count it.

Quaternions: ROS and PyBullet store (x, y, z, w); Pinocchio's ``Quaternion(w, x, y, z)``
constructor takes w first.  Arrays in heeltoe are always **(x, y, z, w)**; convert with
:func:`heeltoe_model.rotations.quat_xyzw_to_wxyz` / ``quat_wxyz_to_xyzw`` at the one place that
needs w first.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, PointStamped, Pose, Quaternion, Vector3, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Header

from heeltoe_model.rotations import rotation_matrix_from_quat  # noqa: F401 - re-exported for the nodes
from heeltoe_msgs_py.contract import FRAME_BASE, FRAME_ODOM, JOINT_NAMES
from heeltoe_msgs_py.samples import (  # noqa: F401 - the samples and their checks, re-exported
    ImuSample,
    JointSample,
    OdomSample,
    WrenchSample,
    joint_sample,
)
from heeltoe_msgs_py.samples import check_finite as _finite
from heeltoe_msgs_py.samples import check_unit_quat as _unit_quat
from heeltoe_msgs_py.samples import joint_order as _joint_order  # noqa: F401 - plan_messages takes it from here
from heeltoe_msgs_py.types import MessageError


# ---- time ----------------------------------------------------------------------------------
def stamp_to_sec(stamp: Time | Duration) -> float:
    """Seconds of a ``builtin_interfaces`` Time or Duration."""
    return float(stamp.sec) + 1e-9 * float(getattr(stamp, "nanosec", 0))


def sec_to_stamp(t: float) -> Time:
    if not math.isfinite(t):
        raise MessageError(f"time {t} is not finite")
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def sec_to_duration(t: float) -> Duration:
    ns = int(round(t * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def header(t: float, frame_id: str = "") -> Header:
    return Header(stamp=sec_to_stamp(t), frame_id=frame_id)


# ---- quaternions -----------------------------------------------------------------------------
def quat_to_msg(q_xyzw: Sequence[float] | np.ndarray) -> Quaternion:
    x, y, z, w = (float(v) for v in q_xyzw)
    return Quaternion(x=x, y=y, z=z, w=w)


def quat_from_msg(q: Quaternion) -> np.ndarray:
    return np.array([q.x, q.y, q.z, q.w], dtype=float)


def _vec3(v: Vector3 | Point) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


# ---- JointState ------------------------------------------------------------------------------
def joint_state_to_arrays(
    msg: JointState, expected: Sequence[str] = JOINT_NAMES, require_velocity: bool = False
) -> JointSample:
    """Validate a JointState and reorder it to ``expected``.

    Raises :class:`MessageError` on unknown/missing/duplicated names, a position/velocity/
    effort array whose length differs from ``name`` (velocity and effort may be empty), or
    any NaN/inf.
    """
    return joint_sample(stamp_to_sec(msg.header.stamp), list(msg.name), np.asarray(msg.position, dtype=float),
                        np.asarray(msg.velocity, dtype=float), np.asarray(msg.effort, dtype=float), expected, require_velocity)


def arrays_to_joint_state(
    t: float,
    position: Sequence[float] | np.ndarray,
    velocity: Sequence[float] | np.ndarray | None = None,
    effort: Sequence[float] | np.ndarray | None = None,
    names: Sequence[str] = JOINT_NAMES,
) -> JointState:
    msg = JointState()
    msg.header = header(t)
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    if velocity is not None:
        msg.velocity = [float(v) for v in velocity]
    if effort is not None:
        msg.effort = [float(v) for v in effort]
    if len(msg.position) != len(msg.name):
        raise MessageError(f"{len(msg.name)} names but {len(msg.position)} positions")
    return msg



def joint_command_message(stamp: Time, frame_id: str, position: np.ndarray, velocity: np.ndarray,
                          names: Sequence[str] = JOINT_NAMES) -> JointState:
    """A ``/joint_commands`` JointState: ``stamp`` (the observation's it answers, copied bit for
    bit), ``frame_id`` (its episode tag), positions and velocities (arrays) in ``names`` order."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = position.tolist()
    msg.velocity = velocity.tolist()
    return msg

# ---- PointStamped ----------------------------------------------------------------------------
def point_stamped(t: float, xyz: Sequence[float] | np.ndarray, frame_id: str = FRAME_ODOM) -> PointStamped:
    x, y, *rest = (float(v) for v in xyz)
    return PointStamped(header=header(t, frame_id), point=Point(x=x, y=y, z=rest[0] if rest else 0.0))


def point_stamped_to_array(msg: PointStamped) -> tuple[float, np.ndarray]:
    return stamp_to_sec(msg.header.stamp), _finite("PointStamped.point", _vec3(msg.point))


# ---- WrenchStamped ---------------------------------------------------------------------------
def arrays_to_wrench(
    t: float, force: Sequence[float] | np.ndarray, torque: Sequence[float] | np.ndarray, frame_id: str
) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header = header(t, frame_id)
    fx, fy, fz = (float(v) for v in force)
    tx, ty, tz = (float(v) for v in torque)
    msg.wrench.force = Vector3(x=fx, y=fy, z=fz)
    msg.wrench.torque = Vector3(x=tx, y=ty, z=tz)
    return msg


def wrench_to_arrays(msg: WrenchStamped, expected_frame: str | None = None) -> WrenchSample:
    """Validated wrench; a wrong ``frame_id`` (when ``expected_frame`` is given) is an error."""
    if expected_frame is not None and msg.header.frame_id != expected_frame:
        raise MessageError(f"WrenchStamped frame_id '{msg.header.frame_id}' is not '{expected_frame}'")
    f = _finite("WrenchStamped.force", _vec3(msg.wrench.force))
    tq = _finite("WrenchStamped.torque", _vec3(msg.wrench.torque))
    return WrenchSample(stamp_to_sec(msg.header.stamp), msg.header.frame_id, f, tq)


# ---- Imu -------------------------------------------------------------------------------------
def arrays_to_imu(
    t: float,
    orientation_xyzw: Sequence[float] | np.ndarray,
    angular_velocity: Sequence[float] | np.ndarray,
    linear_acceleration: Sequence[float] | np.ndarray,
    frame_id: str = FRAME_BASE,
) -> Imu:
    msg = Imu()
    msg.header = header(t, frame_id)
    msg.orientation = quat_to_msg(orientation_xyzw)
    wx, wy, wz = (float(v) for v in angular_velocity)
    ax, ay, az = (float(v) for v in linear_acceleration)
    msg.angular_velocity = Vector3(x=wx, y=wy, z=wz)
    msg.linear_acceleration = Vector3(x=ax, y=ay, z=az)
    return msg


def imu_to_arrays(msg: Imu) -> ImuSample:
    q = _unit_quat("Imu.orientation", quat_from_msg(msg.orientation))
    return ImuSample(
        stamp_to_sec(msg.header.stamp),
        q,
        _finite("Imu.angular_velocity", _vec3(msg.angular_velocity)),
        _finite("Imu.linear_acceleration", _vec3(msg.linear_acceleration)),
    )


# ---- Odometry --------------------------------------------------------------------------------
def arrays_to_odometry(
    t: float,
    position: Sequence[float] | np.ndarray,
    orientation_xyzw: Sequence[float] | np.ndarray,
    linear_velocity: Sequence[float] | np.ndarray,
    angular_velocity: Sequence[float] | np.ndarray,
) -> Odometry:
    """Odometry ``odom -> base_link``.

    REP-105 puts the twist in ``child_frame_id``; heeltoe's ground truth reports it in
    ``odom`` (the world) because that is what the preview controller integrates, and says so
    by leaving ``child_frame_id = base_link`` with the twist rotated to the world -- see the
    README ("frames").  Use :func:`odometry_to_arrays` to read it back.
    """
    msg = Odometry()
    msg.header = header(t, FRAME_ODOM)
    msg.child_frame_id = FRAME_BASE
    px, py, pz = (float(v) for v in position)
    msg.pose.pose = Pose(position=Point(x=px, y=py, z=pz), orientation=quat_to_msg(orientation_xyzw))
    vx, vy, vz = (float(v) for v in linear_velocity)
    wx, wy, wz = (float(v) for v in angular_velocity)
    msg.twist.twist.linear = Vector3(x=vx, y=vy, z=vz)
    msg.twist.twist.angular = Vector3(x=wx, y=wy, z=wz)
    return msg


def odometry_to_arrays(msg: Odometry) -> OdomSample:
    return OdomSample(
        stamp_to_sec(msg.header.stamp),
        _finite("Odometry.position", _vec3(msg.pose.pose.position)),
        _unit_quat("Odometry.orientation", quat_from_msg(msg.pose.pose.orientation)),
        _finite("Odometry.linear", _vec3(msg.twist.twist.linear)),
        _finite("Odometry.angular", _vec3(msg.twist.twist.angular)),
    )


def observation_messages(obs: Any, stamp: Time, episode: str, ft_frames: Sequence[str]) -> list[Any]:
    """The sim's messages of one tick's observation ``obs`` (:class:`heeltoe_msgs_py.types.Observation`)
    in publication order: ``/clock`` (``stamp``), odometry, IMU, the left and right F/T wrenches
    (frames ``ft_frames``) and ``/joint_states`` LAST (it closes the set), its ``frame_id`` the
    lockstep ``episode`` tag."""
    t = obs.t
    js = arrays_to_joint_state(t, obs.q, obs.dq, obs.tau)
    js.header.frame_id = episode
    return [
        Clock(clock=stamp),
        arrays_to_odometry(t, obs.base_position, obs.base_orientation, obs.base_linear_velocity, obs.base_angular_velocity),
        arrays_to_imu(t, obs.imu_orientation, obs.imu_angular_velocity, obs.imu_linear_acceleration, FRAME_BASE),
        arrays_to_wrench(t, obs.wrench_l.force, obs.wrench_l.torque, ft_frames[0]),
        arrays_to_wrench(t, obs.wrench_r.force, obs.wrench_r.torque, ft_frames[1]),
        js,
    ]
