"""Which observation field is not finite (step 1 of the controller tick).

A NaN or ±inf anywhere in the joints, wrenches, IMU or base state makes the controller hold
its last safe command; :func:`observation_is_finite` answers in one check for the common case
(1-D float arrays) and names the first bad field otherwise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from heeltoe_msgs_py.types import Observation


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
