"""Measured ZMP from the two ankle force-torque sensors (thesis 6.2, eq. 6.1-6.2).

Convention (heeltoe_msgs_py.types.Wrench): each sensor reports the wrench the **ground exerts
on the foot**, expressed in the ankle frame, about the ankle point a.

General formula (any foot pose, derived from moment balance)
-------------------------------------------------------------
Rotate the reading to odom: ``f = R f_a``, ``τ = R τ_a`` (R: ankle orientation in odom; τ still
about a).  The ground's contact forces on one foot are equivalent to the resultant f acting at
the centre of pressure p on the ground plane (p_z = 0) plus a free moment about the vertical
only.  Moving the moment from a to p, ``τ_p = τ - (p - a) × f`` must have zero x and y
components::

    τ_x - [(p_y - a_y) f_z - (0 - a_z) f_y] = 0   ⇒   p_y = a_y + (τ_x - a_z f_y) / f_z
    τ_y - [(0 - a_z) f_x - (p_x - a_x) f_z] = 0   ⇒   p_x = a_x - (τ_y + a_z f_x) / f_z

a_z is the ankle height above the ground.  Nothing assumes the foot is flat: a foot pitched onto
its toe edge has its ankle behind and above the contact, R ≠ I mixes the sensor axes, and the
formula still returns the toe edge (tested).

Flat-foot special case = eq. (6.1): R = I, so (f, τ) are the sensor's own components and
p - a = (-(τ_y + z_ankle F_x), τ_x - z_ankle F_y) / F_z.  The thesis' (6.1) has the same
structure (τ_y with z F_x of equal sign, τ_x with z F_y of opposite sign) but both relative terms
with the opposite overall sign: X = (τ_y + z F_x)/F_z, Y = (-τ_x + z F_y)/F_z.  Flipping the
sign of the whole wrench does not change the CoP (it is a ratio), so the thesis' signs
correspond to a mixed convention (F_z taken as the load on the ground, -F_z here, with τ and
F_x, F_y as the reaction) or to its left-handed y-right frame.  Between (6.1) and (6.2) the
per-foot signs agree; (6.2) however drops the ankle positions: summing torques taken about two
different ankles is only meaningful with the moment transfer a × f, i.e.

    X_zmp = Σ_i (a_x,i F_z,i - τ_y,i - a_z,i F_x,i) / Σ_i F_z,i                          (6.2, fixed)
    Y_zmp = Σ_i (a_y,i F_z,i + τ_x,i - a_z,i F_y,i) / Σ_i F_z,i

which is the F_z-weighted mean of the per-foot CoPs (each term is p_i F_z,i) and equals the
ZMP of the total ground wrench about the odom origin.  A foot counts only while its vertical
force exceeds ``contact_force_threshold``; with no loaded foot the ZMP is undefined (None) --
never the result of a division by ~0.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from heeltoe_msgs_py.contract import SIDES
from heeltoe_msgs_py.types import Wrench


class ZmpMeasurementError(ValueError):
    """Bad input to the ZMP measurement (the message names the value and the limit)."""


@dataclass(frozen=True)
class ZmpMeasurement:
    """A defined measured ZMP."""

    zmp: np.ndarray  # (2,) [m] in odom, on z = 0
    total_force_z: float  # Σ F_z of the loaded feet [N]
    cop: dict[str, np.ndarray]  # side prefix -> (2,) CoP of each loaded foot [m]
    force_z: dict[str, float]  # side prefix -> vertical force in odom [N] (every foot)


def foot_cop(
    force_in_ankle: np.ndarray,
    torque_in_ankle: np.ndarray,
    R_ankle_in_odom: np.ndarray,
    p_ankle_in_odom: np.ndarray,
) -> tuple[np.ndarray, float]:
    """(CoP (2,) on z = 0 [m], f_z in odom [N]) of one foot; the CoP is NaN where f_z == 0.

    Callers must check f_z against a threshold before using the CoP.
    """
    px, py, fz = _foot_cop(force_in_ankle, torque_in_ankle, R_ankle_in_odom, p_ankle_in_odom)
    return np.array([px, py]), fz


def _foot_cop(force_in_ankle: np.ndarray, torque_in_ankle: np.ndarray, R: np.ndarray,
              p_ankle_in_odom: np.ndarray) -> tuple[float, float, float]:
    """:func:`foot_cop` as Python floats (px, py, f_z): the rotations by numpy, the rest scalar."""
    f0, f1, f2 = (R @ np.asarray(force_in_ankle, dtype=float)).tolist()
    t0, t1, _ = (R @ np.asarray(torque_in_ankle, dtype=float)).tolist()
    a0, a1, a2 = np.asarray(p_ankle_in_odom, dtype=float).tolist()
    if f2 == 0.0:
        return math.nan, math.nan, 0.0
    return a0 - (t1 + a2 * f0) / f2, a1 + (t0 - a2 * f1) / f2, f2


def measure_zmp(
    wrenches: Mapping[str, Wrench],
    ankle_poses: Mapping[str, tuple[np.ndarray, np.ndarray]],
    contact_force_threshold: float,
) -> ZmpMeasurement | None:
    """Measured ZMP in odom (eq. 6.2, fixed), or None if no foot carries > threshold [N].

    ``wrenches``: side prefix ('l_', 'r_') -> ground-on-foot wrench in the ankle frame about the
    ankle; ``ankle_poses``: side -> (R (3×3), p (3,)) of the ankle frame in odom.
    """
    if not (math.isfinite(contact_force_threshold) and contact_force_threshold > 0.0):
        raise ZmpMeasurementError(
            f"contact_force_threshold = {contact_force_threshold} N must be a finite number > 0"
        )
    nx = ny = 0.0
    den = 0.0
    cops: dict[str, np.ndarray] = {}
    fzs: dict[str, float] = {}
    for side in SIDES:
        if side not in wrenches:
            continue
        w = wrenches[side]
        R, p = ankle_poses[side]
        px, py, fz = _foot_cop(w.force, w.torque, R, p)
        fzs[side] = fz
        if fz > contact_force_threshold and math.isfinite(px) and math.isfinite(py):
            cops[side] = np.array([px, py])
            nx += fz * px  # Σ F_z,i p_i, per axis (the (2,) sum before, element by element)
            ny += fz * py
            den += fz
    if not cops:
        return None
    return ZmpMeasurement(zmp=np.array([nx / den, ny / den]), total_force_z=den, cop=cops, force_z=fzs)


def ankle_poses(
    fk: Callable[[str, np.ndarray], tuple[np.ndarray, np.ndarray]],
    q: np.ndarray,
    R_base_in_odom: np.ndarray,
    p_base_in_odom: np.ndarray,
    ankle_height: float,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Ankle poses (R, p) in odom from leg FK of the 12 joints and the base pose.

    ``fk(side, q6)`` gives the sole frame in base_link; the ankle point lies ``ankle_height``
    above it along the sole's z axis (the same orientation).
    """
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for i, side in enumerate(SIDES):
        R_s, p_s = fk(side, q[6 * i : 6 * i + 6])
        R = R_base_in_odom @ R_s
        p = R_base_in_odom @ p_s + p_base_in_odom
        if ankle_height:
            p = p + ankle_height * R[:, 2]
        out[side] = (R, p)
    return out


def ankle_poses_from_kinematics(
    kinematics: object,
    q: np.ndarray,
    R_base_in_odom: np.ndarray,
    p_base_in_odom: np.ndarray,
    ankle_height: float,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """:func:`ankle_poses` with ``kinematics.leg_fk(side, q6)`` as the leg FK."""
    return ankle_poses(kinematics.leg_fk, q, R_base_in_odom, p_base_in_odom, ankle_height)  # type: ignore[attr-defined]
