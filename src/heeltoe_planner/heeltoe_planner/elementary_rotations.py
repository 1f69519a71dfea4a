"""Elementary rotations of the leg chain and the geodesic angle between rotations.

``Rx``, ``Ry`` (REP-103 pitch sign), ``Rz`` by an angle [rad] -- the factors of the chain
``R = Rz(q1) Rx(q2) Ry(φ) Rx(q6)`` of :mod:`heeltoe_planner.leg_geometry` (thesis eq. 2.7 with
yaw and roll) -- a vectorised ``Ry``, and ``|log(R0ᵀ R1)|``, the angle the planner's FK checks
and the IK tests compare sole orientations by.
"""

from __future__ import annotations

import math

import numpy as np


def rot_x(a: float) -> np.ndarray:
    """Rotation by ``a`` [rad] about +x."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation by ``a`` [rad] about +y (a positive pitch; REP-103)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation by ``a`` [rad] about +z."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y_many(a: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations about +y by the angles ``a`` (N,) [rad]."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 2] = s
    out[..., 1, 1] = 1.0
    out[..., 2, 0] = -s
    out[..., 2, 2] = c
    return out


def rotation_angle_between(R0: np.ndarray, R1: np.ndarray) -> np.ndarray | float:
    """Geodesic angle [rad] between rotations, ``|log(R0ᵀ R1)|``; works on (3,3) or (N,3,3)."""
    tr = np.einsum("...ji,...ji->...", R0, R1)  # trace(R0ᵀ R1)
    c = np.clip(0.5 * (tr - 1.0), -1.0, 1.0)
    # acos loses precision near 0: use atan2(|sin|, cos) with |sin| from the skew part
    M = np.einsum("...ji,...jk->...ik", R0, R1)
    v = np.stack([M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0], M[..., 1, 0] - M[..., 0, 1]], -1)
    s = 0.5 * np.linalg.norm(v, axis=-1)
    ang = np.arctan2(s, c)
    return float(ang) if np.ndim(ang) == 0 else ang
