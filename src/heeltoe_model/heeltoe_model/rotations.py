"""Rotations, ROS-free: the one place rotations are built and quaternions and matrices converted.

Quaternions are (x, y, z, w) everywhere in heeltoe (ROS and PyBullet order); Pinocchio's
``Quaternion(w, x, y, z)`` takes w first (:func:`quat_xyzw_to_wxyz`, :func:`quat_wxyz_to_xyzw`).

- :func:`rot_x`, :func:`rot_y` (REP-103 pitch sign), :func:`rot_z`: elementary rotations by an
  angle [rad] -- the factors of the chain ``R = Rz(q1) Rx(q2) Ry(φ) Rx(q6)`` of
  :mod:`heeltoe_model.leg_geometry` (thesis eq. 2.7 with yaw and roll) -- and a vectorised
  :func:`rot_y_many`;
- :func:`rotation_angle_between`: ``|log(R0ᵀ R1)|``, the angle the planner's FK checks and the
  IK tests compare sole orientations by;
- :func:`rotation_matrix_from_quat`, :func:`rotation_matrices_from_quat` (the same floating-point
  operations element for element, vectorised): R(q) of the normalised q,

      R = [[1 - 2(y² + z²), 2(xy - zw), 2(xz + yw)],
           [2(xy + zw), 1 - 2(x² + z²), 2(yz - xw)],
           [2(xz - yw), 2(yz + xw), 1 - 2(x² + y²)]];

- :func:`quat_from_matrix`, :func:`quat_from_matrix_many`: Shepperd's method (divide by the
  largest of 4w², 4x², 4y², 4z²), sign chosen so that w >= 0 (the hemisphere the modified
  Rodrigues parameters of the thesis' eq. 6.10 are regular on);
- :func:`rotate`: exp([r]×) R, a rotation matrix turned by a rotation vector (Rodrigues).

The PyBullet backend keeps PyBullet's own ``getMatrixFromQuaternion`` for PyBullet's states: it
differs from :func:`rotation_matrix_from_quat` in the last bit for ~45 % of quaternions, and the
lockstep walk is compared bit for bit with recordings made with it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


class RotationError(ValueError):
    """A quaternion that is no rotation (zero or non-finite norm); the message names it."""


def quat_xyzw_to_wxyz(q: Sequence[float] | np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array([w, x, y, z], dtype=float)


def quat_wxyz_to_xyzw(q: Sequence[float] | np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([x, y, z, w], dtype=float)


def quat_from_pitch(pitch: float) -> np.ndarray:
    """(x, y, z, w) of a rotation by ``pitch`` [rad] about +y."""
    return np.array([0.0, math.sin(0.5 * pitch), 0.0, math.cos(0.5 * pitch)])


def rotation_matrix_from_quat(q_xyzw: Sequence[float] | np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of the quaternion (x, y, z, w), normalised first."""
    x, y, z, w = (float(v) for v in q_xyzw)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n == 0.0 or not math.isfinite(n):
        raise RotationError(f"quaternion {tuple(q_xyzw)} has no rotation (norm {n})")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotation_matrices_from_quat(quat: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices of (N, 4) quaternions (x, y, z, w): :func:`rotation_matrix_from_quat`
    vectorised, the same floating-point operations element for element (bit-identical)."""
    x, y, z, w = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    nrm = np.sqrt(x * x + y * y + z * z + w * w)
    if np.any(nrm == 0.0) or not np.all(np.isfinite(nrm)):
        k = int(np.flatnonzero((nrm == 0.0) | ~np.isfinite(nrm))[0])
        rotation_matrix_from_quat(quat[k])  # raises with its message
    x, y, z, w = x / nrm, y / nrm, z / nrm, w / nrm
    R = np.empty((quat.shape[0], 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - z * w)
    R[:, 0, 2] = 2 * (x * z + y * w)
    R[:, 1, 0] = 2 * (x * y + z * w)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - x * w)
    R[:, 2, 0] = 2 * (x * z - y * w)
    R[:, 2, 1] = 2 * (y * z + x * w)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion (x, y, z, w), w >= 0, of a rotation matrix ``R`` (3, 3): the scalar
    fast path of :func:`quat_from_matrix_many`."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = R.tolist()
    tr = m00 + m11 + m22
    if tr >= m00 and tr >= m11 and tr >= m22:
        s = 2.0 * math.sqrt(max(1.0 + tr, 1e-300))
        q = [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s]
    elif m00 >= m11 and m00 >= m22:
        s = 2.0 * math.sqrt(max(1.0 + m00 - m11 - m22, 1e-300))
        q = [0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s]
    elif m11 >= m22:
        s = 2.0 * math.sqrt(max(1.0 + m11 - m00 - m22, 1e-300))
        q = [(m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s]
    else:
        s = 2.0 * math.sqrt(max(1.0 + m22 - m00 - m11, 1e-300))
        q = [(m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s]
    out = np.array(q)
    out /= math.sqrt(float(out @ out))
    return -out if out[3] < 0.0 else out


def quat_from_matrix_many(R: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (x, y, z, w), w >= 0, of rotation matrices ``R`` (N, 3, 3)
    (Shepperd's method, see the module docstring)."""
    R = np.asarray(R, dtype=float)
    n = R.shape[0]
    m00, m11, m22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack([tr, m00, m11, m22], axis=1)
    k = np.argmax(cand, axis=1)
    q = np.empty((n, 4))
    # case w largest
    i = k == 0
    s = np.sqrt(np.maximum(1.0 + tr[i], 1e-300)) * 2.0  # 4w
    q[i, 3] = 0.25 * s
    q[i, 0] = (R[i, 2, 1] - R[i, 1, 2]) / s
    q[i, 1] = (R[i, 0, 2] - R[i, 2, 0]) / s
    q[i, 2] = (R[i, 1, 0] - R[i, 0, 1]) / s
    i = k == 1
    s = np.sqrt(np.maximum(1.0 + m00[i] - m11[i] - m22[i], 1e-300)) * 2.0  # 4x
    q[i, 3] = (R[i, 2, 1] - R[i, 1, 2]) / s
    q[i, 0] = 0.25 * s
    q[i, 1] = (R[i, 0, 1] + R[i, 1, 0]) / s
    q[i, 2] = (R[i, 0, 2] + R[i, 2, 0]) / s
    i = k == 2
    s = np.sqrt(np.maximum(1.0 + m11[i] - m00[i] - m22[i], 1e-300)) * 2.0  # 4y
    q[i, 3] = (R[i, 0, 2] - R[i, 2, 0]) / s
    q[i, 0] = (R[i, 0, 1] + R[i, 1, 0]) / s
    q[i, 1] = 0.25 * s
    q[i, 2] = (R[i, 1, 2] + R[i, 2, 1]) / s
    i = k == 3
    s = np.sqrt(np.maximum(1.0 + m22[i] - m00[i] - m11[i], 1e-300)) * 2.0  # 4z
    q[i, 3] = (R[i, 1, 0] - R[i, 0, 1]) / s
    q[i, 0] = (R[i, 0, 2] + R[i, 2, 0]) / s
    q[i, 1] = (R[i, 1, 2] + R[i, 2, 1]) / s
    q[i, 2] = 0.25 * s
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0.0] *= -1.0
    return q


def rotate(rv: np.ndarray, R: np.ndarray) -> np.ndarray:
    """exp([rv]×) R: ``R`` turned by the rotation vector ``rv`` [rad] (Rodrigues)."""
    th = float(np.linalg.norm(rv))
    if th <= 1e-12:
        return R
    a = rv / th
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return (np.eye(3) + math.sin(th) * K + (1.0 - math.cos(th)) * (K @ K)) @ R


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


__all__ = [
    "RotationError",
    "quat_from_matrix",
    "quat_from_matrix_many",
    "quat_from_pitch",
    "quat_wxyz_to_xyzw",
    "quat_xyzw_to_wxyz",
    "rot_x",
    "rot_y",
    "rot_y_many",
    "rot_z",
    "rotate",
    "rotation_angle_between",
    "rotation_matrices_from_quat",
    "rotation_matrix_from_quat",
]
