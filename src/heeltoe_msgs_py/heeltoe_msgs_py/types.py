"""Plain data exchanged between the world (sim backend or an ideal model) and the controller core.

These are what the backend seam ``reset() / step(command) -> observation`` speaks, so the
controller core runs against PyBullet or an ideal model with the same code, and the nodes only
convert them to and from messages (a malformed one: :class:`MessageError`).  All arrays are numpy, SI units, joints in
:data:`heeltoe_msgs_py.contract.JOINT_NAMES` order, quaternions (x, y, z, w).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


class MessageError(ValueError):
    """A message is malformed; the text says which field and why (raised by the conversions,
    :mod:`heeltoe_msgs_py.conversions` and :mod:`heeltoe_msgs_py.plan_messages`)."""


@dataclass(frozen=True)
class Wrench:
    """A six-axis force-torque reading.

    Convention (documented in the README): the wrench the **ground exerts on the foot**,
    expressed in the ankle frame (``l_ankle`` / ``r_ankle``) and taken about the ankle point.
    Standing still, ``force[2] ≈ +m g`` of the load the foot carries.
    """

    force: np.ndarray  # (3,) [N]
    torque: np.ndarray  # (3,) [N m]


@dataclass(frozen=True)
class JointCommand:
    """Position + velocity feed-forward for the 12 joints."""

    position: np.ndarray  # (12,) [rad]
    velocity: np.ndarray  # (12,) [rad/s]


@dataclass(frozen=True)
class Observation:
    """Everything the sim reports at one control tick (sim time ``t``)."""

    t: float  # [s]
    q: np.ndarray  # (12,) [rad]
    dq: np.ndarray  # (12,) [rad/s]
    tau: np.ndarray  # (12,) [N m] applied joint efforts
    wrench_l: Wrench
    wrench_r: Wrench
    imu_orientation: np.ndarray  # (4,) xyzw, base_link in odom
    imu_angular_velocity: np.ndarray  # (3,) [rad/s] in base_link
    imu_linear_acceleration: np.ndarray  # (3,) [m/s^2] specific force in base_link (+g up at rest)
    base_position: np.ndarray  # (3,) ground truth base_link origin in odom [m]
    base_orientation: np.ndarray  # (4,) xyzw ground truth
    base_linear_velocity: np.ndarray  # (3,) [m/s] in odom
    base_angular_velocity: np.ndarray  # (3,) [rad/s] in odom
    # ground truth only (report / tests, never used for control):
    contact_points: dict[str, np.ndarray] = field(default_factory=dict)  # side prefix -> (K, 3) in odom
    sole_pose: dict[str, np.ndarray] = field(default_factory=dict)  # side prefix -> (x, y, z, pitch)
