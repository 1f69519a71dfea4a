"""The validated sensor samples a message is read into, and the checks that validate them (ROS-free).

Shared by the two readers of the same messages: :mod:`heeltoe_msgs_py.conversions` (from rclpy
message objects) and :mod:`heeltoe_msgs_py.sensor_wire` (from their CDR bytes), so both return the
same value objects and raise the same :class:`MessageError` for the same defects.  Moved verbatim
out of ``conversions`` (which re-exports every name: ``cv.JointSample``, ``cv._finite`` ... work
as before)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from heeltoe_msgs_py.types import MessageError


def check_finite(name: str, values: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(values)):
        bad = np.flatnonzero(~np.isfinite(np.ravel(values)))
        raise MessageError(f"{name} has non-finite values at index {bad.tolist()}")
    return values


def check_unit_quat(name: str, q: np.ndarray) -> np.ndarray:
    """A finite quaternion whose norm is 1 within 1e-3 (a rotation), else MessageError."""
    check_finite(name, q)
    n = float(np.linalg.norm(q))
    if not abs(n - 1.0) <= 1e-3:
        raise MessageError(f"{name} {tuple(float(v) for v in q)} has norm {n:.6g}, not a unit quaternion")
    return q


# ---- JointState ------------------------------------------------------------------------------
@dataclass(frozen=True)
class JointSample:
    """Positions [rad], velocities [rad/s] and efforts [N m] in :data:`JOINT_NAMES` order."""

    t: float
    position: np.ndarray
    velocity: np.ndarray | None
    effort: np.ndarray | None


def joint_order(names: Sequence[str], expected: Sequence[str]) -> np.ndarray:
    seen: set[str] = set()
    dups = sorted({n for n in names if n in seen or seen.add(n)})  # type: ignore[func-returns-value]
    if dups:
        raise MessageError(f"duplicated joint names {dups}")
    unknown = sorted(set(names) - set(expected))
    if unknown:
        raise MessageError(f"unknown joint names {unknown}")
    missing = [n for n in expected if n not in seen]
    if missing:
        raise MessageError(f"missing joint names {missing}")
    index = {n: i for i, n in enumerate(names)}
    return np.array([index[n] for n in expected], dtype=int)


def joint_sample(t: float, names: list[str], pos: np.ndarray, vel: np.ndarray, eff: np.ndarray,
                 expected: Sequence[str], require_velocity: bool) -> JointSample:
    """A JointState's fields (``pos``/``vel``/``eff`` float arrays) validated and reordered to
    ``expected`` (the checks of :func:`heeltoe_msgs_py.conversions.joint_state_to_arrays`, in its order)."""
    n = len(names)
    if pos.size != n:
        raise MessageError(f"JointState has {n} names but {pos.size} positions")
    if vel.size not in (0, n):
        raise MessageError(f"JointState has {n} names but {vel.size} velocities")
    if eff.size not in (0, n):
        raise MessageError(f"JointState has {n} names but {eff.size} efforts")
    if require_velocity and vel.size == 0:
        raise MessageError("JointState has no velocities")
    order = joint_order(names, expected)
    check_finite("JointState.position", pos)
    check_finite("JointState.velocity", vel)
    check_finite("JointState.effort", eff)
    return JointSample(
        t=t,
        position=pos[order],
        velocity=vel[order] if vel.size else None,
        effort=eff[order] if eff.size else None,
    )


# ---- WrenchStamped, Imu, Odometry ------------------------------------------------------------
@dataclass(frozen=True)
class WrenchSample:
    t: float
    frame_id: str
    force: np.ndarray  # [N]
    torque: np.ndarray  # [N m]


@dataclass(frozen=True)
class ImuSample:
    t: float
    orientation_xyzw: np.ndarray
    angular_velocity: np.ndarray  # [rad/s] in base_link
    linear_acceleration: np.ndarray  # [m/s^2] specific force in base_link (includes -g)


@dataclass(frozen=True)
class OdomSample:
    t: float
    position: np.ndarray  # base_link origin in odom [m]
    orientation_xyzw: np.ndarray
    linear_velocity: np.ndarray  # [m/s] expressed in odom (see conversions.arrays_to_odometry)
    angular_velocity: np.ndarray  # [rad/s] expressed in odom
