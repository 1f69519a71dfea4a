"""The controller tick's safety checks: which observation field is not finite (step 1), whether
the trunk has fallen (step 2) and whether the command is finite (step 5).

A NaN or ±inf anywhere in the joints, wrenches, IMU or base state makes the controller hold
its last safe command; :func:`observation_is_finite` answers in one check for the common case
(1-D float arrays) and names the first bad field otherwise.  A trunk tilted more than
``fall_tilt`` or lower than ``fall_height`` latches FALLEN (:func:`fall_reason`); a command with
a NaN or ±inf is not sent (:func:`command_is_finite`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from heeltoe_msgs_py.types import JointCommand, Observation


def _invalid_field(obs: Observation) -> str | None:
    """Name of the first non-finite field the controller uses, else None."""
    fields: tuple[tuple[str, Any], ...] = (
        ("q", obs.q),
        ("dq", obs.dq),
        ("wrench_l.force", obs.wrench_l.force),
        ("wrench_l.torque", obs.wrench_l.torque),
        ("wrench_r.force", obs.wrench_r.force),
        ("wrench_r.torque", obs.wrench_r.torque),
        ("imu_orientation", obs.imu_orientation),
        ("base_position", obs.base_position),
        ("base_orientation", obs.base_orientation),
        ("base_linear_velocity", obs.base_linear_velocity),
    )
    try:  # the common case: one check instead of ten (1-D float arrays, as the sim and the node give)
        flat = np.concatenate([v for _, v in fields])
        if math.isfinite(flat.sum()) or np.isfinite(flat).all():  # a finite sum: every element finite
            return None
    except (TypeError, ValueError):  # other shapes or types: the field-by-field check below
        pass
    for name, v in fields:
        a = np.asarray(v, dtype=float)
        if not np.isfinite(a).all():
            return name
    return None


def observation_is_finite(obs: Observation) -> bool:
    return _invalid_field(obs) is None


def fall_reason(R_base: np.ndarray, p_base: np.ndarray, fall_tilt: float, fall_height: float) -> str | None:
    """Why the trunk pose (R, p) in odom counts as fallen -- its tilt acos(R_zz) > ``fall_tilt``
    [rad] or its height p_z < ``fall_height`` [m] -- or None."""
    tilt = math.acos(max(-1.0, min(1.0, R_base[2, 2])))
    if tilt > fall_tilt or p_base[2] < fall_height:
        return (
            f"trunk tilt {math.degrees(tilt):.1f} deg > {math.degrees(fall_tilt):.1f} deg"
            if tilt > fall_tilt
            else f"trunk height {p_base[2]:.3f} m < {fall_height} m"
        )
    return None


def command_is_finite(cmd: JointCommand) -> bool:
    """Every position and velocity of ``cmd`` is finite."""
    # a finite sum means every element is finite (a NaN or ±inf makes it non-finite); only a
    # non-finite sum (or an overflow of huge finite values) needs the element-wise check
    pos, vel = np.asarray(cmd.position), np.asarray(cmd.velocity)
    return (math.isfinite(pos.sum()) and math.isfinite(vel.sum())) or bool(
        np.isfinite(pos).all() and np.isfinite(vel).all()
    )
