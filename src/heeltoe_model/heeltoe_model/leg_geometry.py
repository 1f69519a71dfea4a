"""Closed-form forward kinematics and Jacobian of one 6-DoF leg (no Pinocchio).

The chain :func:`heeltoe_model.robot.generate_urdf` writes::

    T_base_sole(q) = Trans(h_s) Rz(q1) Rx(q2) Ry(q3) Trans(0, 0, -l_t) Ry(q4)
                     Trans(0, 0, -l_s) Ry(q5) Rx(q6) Trans(0, 0, -a_h)

with ``q = [hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll]`` [rad]; for
``q1 = q2 = q6 = 0`` and ``a_h = 0`` it is the thesis' centre-of-foot eq. (2.7) with ``θ = -q``
(see :mod:`heeltoe_model.kinematics` for the sole pose in closed form).  :class:`LegGeometry`
serves the controller's hot path and the vectorised planner; :class:`KinematicsError` and the
input checks are shared with :class:`heeltoe_model.kinematics.RobotKinematics`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from heeltoe_model.joints import SIDES
from heeltoe_model.robot import RobotParams

ArrayLike = Sequence[float] | np.ndarray


class KinematicsError(ValueError):
    """Bad input to a kinematics function (unknown side or frame, wrong shape, NaN)."""


def _check_side(side: str) -> str:
    if side not in SIDES:
        raise KinematicsError(f"side {side!r} must be one of {SIDES}")
    return side


def _as_array(name: str, value: ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise KinematicsError(f"{name} has shape {arr.shape}, expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise KinematicsError(f"{name} = {arr.tolist()} has non-finite values")
    return arr


def _as_batch(name: str, value: ArrayLike, tail: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1 + len(tail) or arr.shape[1:] != tail:
        raise KinematicsError(f"{name} has shape {arr.shape}, expected (N, {', '.join(map(str, tail))})")
    if not np.all(np.isfinite(arr)):
        raise KinematicsError(f"{name} has non-finite values")
    return arr


@dataclass(frozen=True)
class LegGeometry:
    """The numbers of one leg's chain (see the module docstring) [m]."""

    thigh_length: float  # l_t
    shank_length: float  # l_s
    ankle_height: float  # a_h: ankle point above the sole along the foot's z
    hip_y: dict[str, float]  # y of the hip point in base_link per side

    @classmethod
    def from_robot(cls, robot: RobotParams) -> LegGeometry:
        return cls(
            thigh_length=robot.thigh_length,
            shank_length=robot.shank_length,
            ankle_height=robot.ankle_height,
            hip_y={s: float(robot.hip_offsets[s][1]) for s in SIDES},
        )

    def hip_point(self, side: str) -> np.ndarray:
        """Hip point (intersection of the three hip axes) in base_link [m]."""
        return np.array([0.0, self.hip_y[_check_side(side)], 0.0])

    # -- scalar, for the controller hot path ---------------------------------------------
    def fk(self, side: str, q6: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Pose (R (3x3), p (3,) [m]) of ``<side>sole`` in base_link for the leg joints ``q6``."""
        hy = self.hip_y[side]
        q1, q2, q3, q4, q5, q6_ = q6.tolist() if isinstance(q6, np.ndarray) else (float(v) for v in q6)
        lt, ls, ah = self.thigh_length, self.shank_length, self.ankle_height
        c1, s1 = math.cos(q1), math.sin(q1)
        c2, s2 = math.cos(q2), math.sin(q2)
        c6, s6 = math.cos(q6_), math.sin(q6_)
        a, b = q3, q3 + q4
        phi = b + q5
        cp, sp = math.cos(phi), math.sin(phi)
        # ankle-to-sole offset and hip-to-ankle vector in the hip-pitch frame (after yaw, roll)
        ux = -lt * math.sin(a) - ls * math.sin(b) - ah * sp * c6
        uy = ah * s6
        uz = -lt * math.cos(a) - ls * math.cos(b) - ah * cp * c6
        # A = Rz(q1) Rx(q2)
        a00, a01, a02 = c1, -s1 * c2, s1 * s2
        a10, a11, a12 = s1, c1 * c2, -c1 * s2
        a21, a22 = s2, c2
        p = np.array(
            [a00 * ux + a01 * uy + a02 * uz, hy + a10 * ux + a11 * uy + a12 * uz, a21 * uy + a22 * uz]
        )
        # B = Ry(phi) Rx(q6)
        b00, b01, b02 = cp, sp * s6, sp * c6
        b11, b12 = c6, -s6
        b20, b21, b22 = -sp, cp * s6, cp * c6
        R = np.array(
            [
                [a00 * b00 + a02 * b20, a00 * b01 + a01 * b11 + a02 * b21, a00 * b02 + a01 * b12 + a02 * b22],
                [a10 * b00 + a12 * b20, a10 * b01 + a11 * b11 + a12 * b21, a10 * b02 + a11 * b12 + a12 * b22],
                [a22 * b20, a21 * b11 + a22 * b21, a21 * b12 + a22 * b22],
            ]
        )
        return R, p

    # -- vectorised -------------------------------------------------------------------------
    def _chain_many(self, side: str, q: np.ndarray) -> dict[str, np.ndarray]:
        """Joint axes and origins (in base_link) of the chain for (N, 6) joint vectors."""
        hy = self.hip_y[side]
        lt, ls, ah = self.thigh_length, self.shank_length, self.ankle_height
        n = q.shape[0]
        q1, q2, q3, q4, q5, q6 = (q[:, i] for i in range(6))
        c1, s1, c2, s2 = np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2)
        c6, s6 = np.cos(q6), np.sin(q6)
        a, b = q3, q3 + q4
        phi = b + q5
        cp, sp = np.cos(phi), np.sin(phi)
        A = np.empty((n, 3, 3))
        A[:, 0, 0], A[:, 0, 1], A[:, 0, 2] = c1, -s1 * c2, s1 * s2
        A[:, 1, 0], A[:, 1, 1], A[:, 1, 2] = s1, c1 * c2, -c1 * s2
        A[:, 2, 0], A[:, 2, 1], A[:, 2, 2] = 0.0, s2, c2
        B = np.empty((n, 3, 3))
        B[:, 0, 0], B[:, 0, 1], B[:, 0, 2] = cp, sp * s6, sp * c6
        B[:, 1, 0], B[:, 1, 1], B[:, 1, 2] = 0.0, c6, -s6
        B[:, 2, 0], B[:, 2, 1], B[:, 2, 2] = -sp, cp * s6, cp * c6
        hip = np.array([0.0, hy, 0.0])
        knee_u = np.stack([-lt * np.sin(a), np.zeros(n), -lt * np.cos(a)], axis=1)
        ankle_u = knee_u + np.stack([-ls * np.sin(b), np.zeros(n), -ls * np.cos(b)], axis=1)
        sole_u = ankle_u - ah * np.stack([sp * c6, -s6, cp * c6], axis=1)
        return {
            "A": A,
            "R": np.einsum("nij,njk->nik", A, B),
            "hip": np.broadcast_to(hip, (n, 3)),
            "knee": hip + np.einsum("nij,nj->ni", A, knee_u),
            "ankle": hip + np.einsum("nij,nj->ni", A, ankle_u),
            "sole": hip + np.einsum("nij,nj->ni", A, sole_u),
            "cp": cp,
            "sp": sp,
        }

    def fk_many(self, side: str, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Sole poses (R (N,3,3), p (N,3)) in base_link for joint vectors ``q`` (N, 6)."""
        ch = self._chain_many(_check_side(side), _as_batch("q", q, (6,)))
        return ch["R"], ch["sole"]

    def jacobian_many(self, side: str, q: ArrayLike) -> np.ndarray:
        """(N, 6, 6) geometric Jacobians of ``<side>sole`` relative to base_link.

        Rows ``[v; ω]`` (linear velocity of the sole origin, then angular velocity), both in
        base_link axes -- Pinocchio's ``LOCAL_WORLD_ALIGNED`` with base_link as world.  Column
        i is ``[z_i × (p_sole - o_i); z_i]`` for joint axis ``z_i`` through ``o_i``:
        ``z1 = e_z`` and ``z2 = Rz(q1) e_x`` at the hip point, ``z3 = z4 = z5 = Rz Rx e_y``
        at the hip, knee and ankle, ``z6 = Rz Rx Ry(φ) e_x`` at the ankle.
        """
        q = _as_batch("q", q, (6,))
        ch = self._chain_many(_check_side(side), q)
        A = ch["A"]
        n = q.shape[0]
        z1 = np.broadcast_to(np.array([0.0, 0.0, 1.0]), (n, 3))
        z2 = np.stack([np.cos(q[:, 0]), np.sin(q[:, 0]), np.zeros(n)], axis=1)
        zy = A[:, :, 1]
        z6 = A[:, :, 0] * ch["cp"][:, None] - A[:, :, 2] * ch["sp"][:, None]
        axes = (z1, z2, zy, zy, zy, z6)
        origins = (ch["hip"], ch["hip"], ch["hip"], ch["knee"], ch["ankle"], ch["ankle"])
        J = np.empty((n, 6, 6))
        for i, (z, o) in enumerate(zip(axes, origins)):
            J[:, :3, i] = np.cross(z, ch["sole"] - o)
            J[:, 3:, i] = z
        return J
