"""The whole-body ZMP of many motions on one time grid with one trunk orientation.

:meth:`heeltoe_model.kinematics.RobotKinematics.whole_body_zmp` (its docstring has the
equations) for the planner's whole-body correction, which evaluates the ZMP of the same
samples and trunk orientation several times with new trunk positions and joint angles: what
depends on the grid and the orientation only (the finite-difference coefficients, the
quaternions' hemisphere continuity, their rates, the trunk's angular velocity and rotation
matrices) is computed once, the rest on structure-of-arrays rows.  The floating-point
operations are those of the batched ``whole_body_zmp`` element for element, so the ZMP is
bit-identical to it.
"""

from __future__ import annotations

import numpy as np

from heeltoe_model.centroidal import TreeBody, centroidal_soa, zmp_from_momentum_rate
from heeltoe_model.finite_difference import GridGradient
from heeltoe_model.leg_geometry import KinematicsError
from heeltoe_model.robot import GRAVITY
from heeltoe_model.rotations import rotation_matrices_from_quat


def continuous_quaternions(quat: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) with hemisphere continuity (``q_k · q_{k-1} >= 0``), so that their
    finite differences are meaningful."""
    quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    flip = np.cumprod(np.where(np.einsum("ij,ij->i", quat[1:], quat[:-1]) < 0.0, -1.0, 1.0))
    quat[1:] *= flip[:, None]
    return quat


def omega_from_quat_rate(quat: np.ndarray, dquat: np.ndarray) -> np.ndarray:
    """ω_odom = 2 vec(q̇ ⊗ q*) (N, 3), q = (v, w): vec(a ⊗ b*) = w_b a_v - w_a b_v - a_v × b_v."""
    qv, qw = quat[:, :3], quat[:, 3:]
    dv, dw = dquat[:, :3], dquat[:, 3:]
    return 2.0 * (qw * dv - dw * qv - np.cross(dv, qv))


class WholeBodyZmp:
    """``zmp = WholeBodyZmp(tree, total_mass, t, quat)(base_pos, q)``: the multi-body ZMP (N, 2)
    [m] of base_link positions (N, 3) and joint angles (N, 12) on the grid ``t`` (N,) with the
    base orientations ``quat`` (N, 4) (x, y, z, w), both fixed at construction (validated by
    the caller, :meth:`~heeltoe_model.kinematics.RobotKinematics.whole_body_zmp_evaluator`)."""

    def __init__(self, tree: list[TreeBody], total_mass: float, t: np.ndarray, quat: np.ndarray) -> None:
        self._tree, self._mass, self.n = tree, float(total_mass), t.size
        self._grad = GridGradient(t)
        quat = continuous_quaternions(quat)
        omega = omega_from_quat_rate(quat, self._grad.columns(quat))
        self._omega = np.ascontiguousarray(omega.T)
        self._Rb = np.ascontiguousarray(rotation_matrices_from_quat(quat).transpose(1, 2, 0))

    def __call__(self, base_pos: np.ndarray, q: np.ndarray) -> np.ndarray:
        n = self.n
        if base_pos.shape != (n, 3) or q.shape != (n, 12):
            raise KinematicsError(f"base_pos {base_pos.shape} and q {q.shape} must be ({n}, 3) and ({n}, 12)")
        x = np.empty((15, n))  # rows: base position, joint angles
        x[:3] = base_pos.T
        x[3:] = q.T
        dx = self._grad.rows(x)
        qT = x[3:]
        rel, ang = centroidal_soa(self._tree, self._mass, self._Rb, dx[:3], self._omega, np.cos(qT), np.sin(qT), dx[3:])
        c = np.empty((6, n))  # rows: COM, angular momentum about it
        np.add(x[:3], rel, out=c[:3])
        c[3:] = ang
        d1 = self._grad.rows(c)
        ddc = self._grad.rows(d1[:3])
        return _zmp_rows(self._mass, c[:3], ddc, d1[3:])


def _zmp_rows(mass: float, c: np.ndarray, a: np.ndarray, dL: np.ndarray) -> np.ndarray:
    """:func:`~heeltoe_model.centroidal.zmp_from_momentum_rate` of (3, N) rows (its operations)."""
    fz = mass * (a[2] + GRAVITY)
    if np.any(fz <= 0.0):
        zmp_from_momentum_rate(mass, c.T, a.T, dL.T)  # raises with its message
    x = (fz * c[0] - mass * c[2] * a[0] - dL[1]) / fz
    y = (fz * c[1] - mass * c[2] * a[1] + dL[0]) / fz
    return np.stack([x, y], axis=1)


__all__ = ["WholeBodyZmp", "continuous_quaternions", "omega_from_quat_rate"]
