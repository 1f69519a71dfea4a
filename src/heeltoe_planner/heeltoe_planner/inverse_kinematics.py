"""Leg inverse kinematics (thesis 6.4): analytic, numerical and sampling-based solvers.

Every solver maps a desired pose ``(R, p)`` of the ``<side>sole`` frame relative to
``base_link`` (R: 3x3 rotation, p: position [m]) to the six joints of that leg
``[hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll]`` [rad] and raises
:class:`IKError` (naming the target and why) when the pose is unreachable:

* :class:`AnalyticLegIK` (6.4.2) -- closed form, the robot's three hip axes meet at the hip
  point and its two ankle axes at the ankle point (a Pieper-type 6R chain).  Fast (pure
  ``math``), exact to rounding; the controller calls it for both legs every tick.
* :class:`NumericalLegIK` (6.4.1) -- Pinocchio damped least squares on the SE(3) error with
  random restarts (the role TRAC-IK has in the thesis).
* :class:`SamplingLegIK` (6.4.3, Algorithm 1) -- a database of seeded joint-space samples
  binned into fixed-resolution position cells, with a 6-D kD-tree (position + modified
  Rodrigues parameters, eq. 6.10-6.11, weighted per eq. 6.7) inside each cell.

:func:`make_ik` builds one by name (``analytic | numerical | sampling``, the planner's
``ik_method`` parameter).

The orientation distances of 6.4.3 are module functions: :func:`quaternion_log_distance`
(eq. 6.8), :func:`quaternion_inner_distance` (eq. 6.9) and :func:`se3_distance` (eq. 6.7).
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import time
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.spatial import cKDTree

from heeltoe_msgs_py.contract import LEG_JOINTS, SIDES
from heeltoe_msgs_py.robot import RobotParams, generate_urdf, stand_pose
from heeltoe_msgs_py.rotations import quat_from_matrix, quat_from_matrix_many
from heeltoe_planner.kinematics import LegGeometry, RobotKinematics, rot_y_many

_log = logging.getLogger(__name__)

IK_METHODS = ("analytic", "numerical", "sampling")
_CACHE_VERSION = "sampling-ik-v2"
_REACH_EPS = 1e-10  # [m] a target this far beyond full extension still counts as reachable
_LIMIT_EPS = 1e-9  # [rad] joint-limit tolerance for rounding


class IKError(ValueError):
    """A leg pose has no inverse-kinematics solution; the message names the target and why."""


def _check_side(side: str) -> None:
    if side not in SIDES:
        raise IKError(f"side {side!r} must be one of {SIDES}")


def _fmt_target(side: str, p: Sequence[float] | np.ndarray) -> str:
    return f"{side}sole target p = ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m"


def _as_targets(R: Any, p: Any) -> tuple[np.ndarray, np.ndarray]:
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    if R.ndim != 3 or R.shape[1:] != (3, 3) or p.shape != (R.shape[0], 3):
        raise IKError(f"targets must be R (N, 3, 3) and p (N, 3); got {R.shape} and {p.shape}")
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(p))):
        raise IKError("targets contain non-finite values")
    return R, p


def _mirror_pose(R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reflection through base_link's xz plane, ``M = diag(1, -1, 1)``: (M R M, M p).

    A left-leg pose reflected is a right-leg pose with the mirrored joints
    (:func:`_mirror_joints`): ``M Rz(a) M = Rz(-a)``, ``M Rx(a) M = Rx(-a)``, ``M Ry(a) M = Ry(a)``.
    """
    s = np.array([1.0, -1.0, 1.0])
    return R * s[..., :, None] * s[..., None, :], p * s


_MIRROR_JOINTS = np.array([-1.0, -1.0, 1.0, 1.0, 1.0, -1.0])


def _mirror_joints(q: np.ndarray) -> np.ndarray:
    """Left-leg joints of the mirrored pose: yaw, roll and ankle roll change sign."""
    return q * _MIRROR_JOINTS


# ---------------------------------------------------------------------------------------
# orientation metrics (6.4.3)
# ---------------------------------------------------------------------------------------
def mrp_from_quat(q_xyzw: np.ndarray) -> np.ndarray:
    """Modified Rodrigues parameters, eq. (6.10): ``r = (x, y, z) / (w + 1)``; (..., 4) -> (..., 3).

    ``q`` and ``-q`` are the same rotation but have different MRPs; we take the one of the
    ``w >= 0`` hemisphere, where ``|r| = tan(θ/4) <= 1`` and the only singularity
    (``w = -1``, θ = 2π) is never met.
    """
    q = np.asarray(q_xyzw, dtype=float)
    q = np.where(q[..., 3:4] < 0.0, -q, q)
    return q[..., :3] / (q[..., 3:4] + 1.0)


def quat_from_mrp(r: np.ndarray) -> np.ndarray:
    """Inverse of eq. (6.10), eq. (6.11): unit quaternion (x, y, z, w) of MRPs ``r`` (..., 3)."""
    r = np.asarray(r, dtype=float)
    n2 = np.sum(r * r, axis=-1, keepdims=True)
    return np.concatenate([2.0 * r / (n2 + 1.0), -(n2 - 1.0) / (n2 + 1.0)], axis=-1)


def _quat_relative(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """``q1⁻¹ ⊗ q2`` for unit quaternions (..., 4) in (x, y, z, w) order."""
    x1, y1, z1, w1 = -q1[..., 0], -q1[..., 1], -q1[..., 2], q1[..., 3]  # conjugate
    x2, y2, z2, w2 = q2[..., 0], q2[..., 1], q2[..., 2], q2[..., 3]
    return np.stack(
        [
            w1 * x2 + w2 * x1 + y1 * z2 - z1 * y2,
            w1 * y2 + w2 * y1 + z1 * x2 - x1 * z2,
            w1 * z2 + w2 * z1 + x1 * y2 - y1 * x2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ],
        axis=-1,
    )


def quaternion_log_distance(q1: np.ndarray, q2: np.ndarray) -> np.ndarray | float:
    """Eq. (6.8): ``ρ_r = ‖log(Q1⁻¹ Q2)‖`` for unit quaternions (x, y, z, w), (..., 4).

    The quaternion logarithm of a rotation by θ about u is ``(0, θ/2 u)``, so ``ρ_r = θ/2``
    with θ ∈ [0, π] the geodesic angle between the rotations (``Q`` and ``-Q`` identified:
    we take the log of the representative with ``w >= 0``).  This is half the Riemannian
    distance on SO(3), hence a metric (triangle inequality included).  Computed as
    ``atan2(|vec|, |w|)`` of ``Q1⁻¹ Q2`` (accurate also near 0).
    """
    d = _quat_relative(np.asarray(q1, dtype=float), np.asarray(q2, dtype=float))
    out = np.arctan2(np.linalg.norm(d[..., :3], axis=-1), np.abs(d[..., 3]))
    return float(out) if np.ndim(out) == 0 else out


def quaternion_inner_distance(q1: np.ndarray, q2: np.ndarray, w_r: float = 1.0) -> np.ndarray | float:
    """Eq. (6.9) (Kuffner 2004): ``ρ_r = w_r (1 - |λ|)``, ``λ = Q1 · Q2`` (4-D dot product).

    Note on the thesis' claim: ``1 - |λ| = 1 - cos(θ/2)`` grows like θ²/8 for small angles,
    so as written it does *not* satisfy the triangle inequality (θ = 2a vs a + a gives
    ``1 - cos a > 2 (1 - cos(a/2))``; see the tests).  What does hold, and what the database
    needs, is: it is zero iff the rotations are equal, symmetric, invariant to ``Q -> -Q``,
    and a strictly increasing function of the geodesic angle -- so it ranks neighbours exactly
    as eq. (6.8) does.  Its square root ``sqrt(2 (1 - |λ|)) = min(‖Q1 - Q2‖, ‖Q1 + Q2‖)`` is
    the chordal distance on the quaternion sphere modulo sign, which is a true metric
    (:func:`quaternion_chordal_distance`).
    """
    lam = np.sum(np.asarray(q1, dtype=float) * np.asarray(q2, dtype=float), axis=-1)
    out = w_r * (1.0 - np.minimum(np.abs(lam), 1.0))
    return float(out) if np.ndim(out) == 0 else out


def quaternion_chordal_distance(q1: np.ndarray, q2: np.ndarray) -> np.ndarray | float:
    """``sqrt(2 (1 - |λ|)) = min(‖Q1 - Q2‖, ‖Q1 + Q2‖)``: the metric version of eq. (6.9).

    Computed from the second form, which does not cancel catastrophically for Q1 ≈ ±Q2 (see
    :func:`quaternion_inner_distance`).
    """
    a = np.asarray(q1, dtype=float)
    b = np.asarray(q2, dtype=float)
    out = np.minimum(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))
    return float(out) if np.ndim(out) == 0 else out


def se3_distance(
    p0: np.ndarray, q0: np.ndarray, p1: np.ndarray, q1: np.ndarray, w_t: float = 1.0, w_r: float = 1.0
) -> np.ndarray | float:
    """Eq. (6.7): ``ρ = w_t ‖X0 - X1‖ + w_r ρ_r(R0, R1)`` with ρ_r of eq. (6.8).

    ``p`` positions (..., 3) [m], ``q`` unit quaternions (..., 4) (x, y, z, w).  A sum of two
    metrics with positive weights, so again a metric on SE(3).
    """
    dp = np.linalg.norm(np.asarray(p0, dtype=float) - np.asarray(p1, dtype=float), axis=-1)
    out = w_t * dp + w_r * np.asarray(quaternion_log_distance(q0, q1))
    return float(out) if np.ndim(out) == 0 else out


# ---------------------------------------------------------------------------------------
# common interface
# ---------------------------------------------------------------------------------------
class LegIK(ABC):
    """A leg IK solver.  ``position_tolerance`` [m] / ``orientation_tolerance`` [rad]: the
    guaranteed accuracy of FK(IK(x)) for reachable targets.

    ``R`` must be a proper rotation matrix (not checked on the hot path); ``side`` is
    ``"l_"`` or ``"r_"``.  Solvers hold scratch state (Pinocchio data): one instance per thread.
    """

    method: str = ""
    position_tolerance: float = 0.0
    orientation_tolerance: float = 0.0

    def __init__(self, robot: RobotParams) -> None:
        self.robot = robot
        self.geometry = LegGeometry.from_robot(robot)
        lo, hi = robot.joint_position_bounds()
        self.lower = {"l_": lo[:6].copy(), "r_": lo[6:].copy()}
        self.upper = {"l_": hi[:6].copy(), "r_": hi[6:].copy()}

    @abstractmethod
    def solve(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        """Joints (6,) [rad] placing ``<side>sole`` at (R, p) in base_link; IKError if unreachable."""

    @abstractmethod
    def solve_many(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        """Vectorised :meth:`solve` for R (N, 3, 3), p (N, 3) -> (N, 6)."""

    def _reach_check(self, side: str, R: np.ndarray, p: np.ndarray) -> None:
        """IKError if the hip-ankle distance exceeds l_t + l_s (or is below |l_t - l_s|)."""
        g = self.geometry
        ankle = p + g.ankle_height * R[:, 2]
        d = float(np.linalg.norm(g.hip_point(side) - ankle))
        lt, ls = g.thigh_length, g.shank_length
        if d > lt + ls + _REACH_EPS:
            raise IKError(
                f"{_fmt_target(side, p)} is out of reach by {d - lt - ls:.6f} m "
                f"(hip-ankle distance {d:.6f} m > l_t + l_s = {lt + ls:.6f} m)"
            )
        if d < abs(lt - ls) + 1e-9:
            raise IKError(
                f"{_fmt_target(side, p)} is too close to the hip: hip-ankle distance {d:.6f} m "
                f"<= |l_t - l_s| = {abs(lt - ls):.6f} m"
            )


# ---------------------------------------------------------------------------------------
# analytic (6.4.2)
# ---------------------------------------------------------------------------------------
class AnalyticLegIK(LegIK):
    """Closed-form leg IK (thesis 6.4.2, derived here in full).

    Chain (see :mod:`heeltoe_planner.kinematics`): ``R = Rz(q1) Rx(q2) Ry(q3 + q4 + q5) Rx(q6)``,
    hip point ``h``, ankle point ``a = p + a_h R e_z`` (``a_h`` = ankle_height; ``a = p`` for
    the thesis' robot).  Instead of equating DH products (eq. 6.4-6.6) symbol by symbol, use the
    intersecting axes (Kajita et al., *Introduction to Humanoid Robotics*, 2.5):

    1. The hip seen from the ankle, in the foot frame, depends on the knee and ankle only::

           r = Rᵀ (h - a) = Rx(-q6) [ -l_t sin(q4 + q5) - l_s sin q5,  0,
                                      l_t cos(q4 + q5) + l_s cos q5 ]

    2. Knee, by the law of cosines on ``D = |r|``:
       ``D² = l_t² + l_s² + 2 l_t l_s cos q4`` -> ``q4 = acos((D² - l_t² - l_s²) / (2 l_t l_s))``
       (the bent-forward branch, q4 >= 0).  ``D > l_t + l_s`` is out of reach.
    3. Ankle roll from the y/z components: ``q6 = atan2(r_y, r_z)``.
    4. Ankle pitch: with ``v_z = hypot(r_y, r_z)`` the sagittal vector ``(r_x, v_z)`` has angle
       ``atan2(r_x, v_z) = -q5 - α``, ``α = atan2(l_t sin q4, l_s + l_t cos q4)`` (the angle at
       the ankle between the shank and the ankle-hip line), so ``q5 = -atan2(r_x, v_z) - α``.
    5. Hip: ``H = Rz(q1) Rx(q2) Ry(q3) = R Rx(-q6) Ry(-(q4 + q5))``, and
       ``Rz(a) Rx(b) Ry(c)`` has ``H01 = -sa cb``, ``H11 = ca cb``, ``H21 = sb``,
       ``H20 = -cb sc``, ``H22 = cb cc``, so ``q1 = atan2(-H01, H11)``,
       ``q2 = atan2(H21, hypot(H01, H11))``, ``q3 = atan2(-H20, H22)``.

    Branches: the knee branch q4 >= 0 (the knee's lower limit is ~0) and ``|q2| < π/2`` (the
    hip-roll limits) are fixed; steps 3-4 take ``v_z = +hypot(r_y, r_z)`` (hip above the ankle
    along the foot's z, every walking pose) and fall back to ``v_z = -hypot(r_y, r_z)``
    (``q6 -> q6 ± π``) only if the first branch violates a joint limit.  Within the limits the
    solution is then unique.
    ``q_seed`` is ignored.  ``saturate=True`` (for a controller that must never stop) pulls
    out-of-reach targets onto the reachable sphere and clips joints to their limits instead
    of raising.
    """

    method = "analytic"
    position_tolerance = 1e-9
    orientation_tolerance = 1e-9

    def __init__(self, robot: RobotParams, *, saturate: bool = False) -> None:
        super().__init__(robot)
        self.saturate = bool(saturate)
        g = self.geometry
        self._lt, self._ls, self._ah = g.thigh_length, g.shank_length, g.ankle_height
        self._reach = g.thigh_length + g.shank_length
        self._inner = abs(g.thigh_length - g.shank_length)
        self._lo = {s: self.lower[s].tolist() for s in SIDES}
        self._hi = {s: self.upper[s].tolist() for s in SIDES}

    def solve(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        try:
            hy = self.geometry.hip_y[side]
        except KeyError:
            raise IKError(f"side {side!r} must be one of {SIDES}") from None
        rr = R.tolist() if isinstance(R, np.ndarray) else R
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rr
        px, py, pz = p.tolist() if isinstance(p, np.ndarray) else p
        # step 1: r = Rᵀ (h - p) - a_h e_z
        dx, dy, dz = -px, hy - py, -pz
        rx = r00 * dx + r10 * dy + r20 * dz
        ry = r01 * dx + r11 * dy + r21 * dz
        rz = r02 * dx + r12 * dy + r22 * dz - self._ah
        d2 = rx * rx + ry * ry + rz * rz
        d = math.sqrt(d2)
        if not (d <= self._reach + _REACH_EPS and d > self._inner + 1e-9):
            if not self.saturate or d <= self._inner + 1e-9 or not math.isfinite(d):
                self._raise_reach(side, (px, py, pz), d)
            k = self._reach / d
            rx, ry, rz, d2 = rx * k, ry * k, rz * k, self._reach * self._reach
        lo, hi = self._lo[side], self._hi[side]
        q = self._branch(rr, rx, ry, rz, d2, 1.0)
        bad = self._first_violation(q, lo, hi)
        if bad >= 0:
            # the other ankle branch (hip below the ankle along the foot's z, v_z < 0)
            q2 = self._branch(rr, rx, ry, rz, d2, -1.0)
            if self._first_violation(q2, lo, hi) < 0:
                return np.array(q2)
            if self.saturate:
                return np.array([min(max(v, lo[i]), hi[i]) for i, v in enumerate(q)])
            raise IKError(
                f"{_fmt_target(side, (px, py, pz))}: joint limit violated: {side}{LEG_JOINTS[bad]} "
                f"= {q[bad]:.6f} rad outside [{lo[bad]}, {hi[bad]}] rad"
            )
        return np.array(q)

    @staticmethod
    def _first_violation(q: list[float], lo: list[float], hi: list[float]) -> int:
        for i in range(6):
            if not (lo[i] - _LIMIT_EPS <= q[i] <= hi[i] + _LIMIT_EPS):
                return i
        return -1

    def _branch(
        self, rr: Sequence[Sequence[float]], rx: float, ry: float, rz: float, d2: float, sgn: float
    ) -> list[float]:
        """Steps 2-5 for the ankle branch ``sign(v_z) = sgn``."""
        (_, r01, r02), (_, r11, r12), (r20, r21, r22) = rr
        lt, ls = self._lt, self._ls
        # step 2: knee
        c4 = (d2 - lt * lt - ls * ls) / (2.0 * lt * ls)
        q4 = math.acos(1.0 if c4 > 1.0 else (-1.0 if c4 < -1.0 else c4))
        # step 3-4: ankle
        q6 = math.atan2(sgn * ry, sgn * rz)
        q5 = -math.atan2(rx, sgn * math.hypot(ry, rz)) - math.atan2(lt * math.sin(q4), ls + lt * math.cos(q4))
        # step 5: hip from H = R Rx(-q6) Ry(-(q4 + q5))
        e = q4 + q5
        ce, se = math.cos(e), math.sin(e)
        cd, sd = math.cos(q6), math.sin(q6)
        h01 = r01 * cd - r02 * sd
        h11 = r11 * cd - r12 * sd
        h21 = r21 * cd - r22 * sd
        m = r21 * sd + r22 * cd
        h20 = r20 * ce + m * se
        h22 = -r20 * se + m * ce
        q5 = math.remainder(q5, math.tau)
        return [
            math.atan2(-h01, h11),
            math.atan2(h21, math.hypot(h01, h11)),
            math.atan2(-h20, h22),
            q4,
            q5,
            q6,
        ]

    def _branch_many(self, R: np.ndarray, r: np.ndarray, d: np.ndarray, sgn: float) -> np.ndarray:
        """Vectorised :meth:`_branch`."""
        lt, ls = self._lt, self._ls
        c4 = np.clip((d * d - lt * lt - ls * ls) / (2.0 * lt * ls), -1.0, 1.0)
        q4 = np.arccos(c4)
        q6 = np.arctan2(sgn * r[:, 1], sgn * r[:, 2])
        q5 = -np.arctan2(r[:, 0], sgn * np.hypot(r[:, 1], r[:, 2])) - np.arctan2(lt * np.sin(q4), ls + lt * np.cos(q4))
        e = q4 + q5
        ce, se, cd, sd = np.cos(e), np.sin(e), np.cos(q6), np.sin(q6)
        h01 = R[:, 0, 1] * cd - R[:, 0, 2] * sd
        h11 = R[:, 1, 1] * cd - R[:, 1, 2] * sd
        h21 = R[:, 2, 1] * cd - R[:, 2, 2] * sd
        m = R[:, 2, 1] * sd + R[:, 2, 2] * cd
        h20 = R[:, 2, 0] * ce + m * se
        h22 = -R[:, 2, 0] * se + m * ce
        q5 = np.remainder(q5 + np.pi, 2.0 * np.pi) - np.pi
        return np.stack(
            [np.arctan2(-h01, h11), np.arctan2(h21, np.hypot(h01, h11)), np.arctan2(-h20, h22), q4, q5, q6],
            axis=1,
        )

    def _raise_reach(self, side: str, p: Sequence[float], d: float) -> None:
        if not math.isfinite(d):
            raise IKError(f"{side}sole target has non-finite values: p = {tuple(p)}")
        if d > self._reach:
            raise IKError(
                f"{_fmt_target(side, p)} is out of reach by {d - self._reach:.6f} m "
                f"(hip-ankle distance {d:.6f} m > l_t + l_s = {self._reach:.6f} m)"
            )
        raise IKError(
            f"{_fmt_target(side, p)} is too close to the hip: hip-ankle distance {d:.6f} m "
            f"<= |l_t - l_s| = {self._inner:.6f} m"
        )

    def solve_many(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        _check_side(side)
        R, p = _as_targets(R, p)
        ah = self._ah
        hip = self.geometry.hip_point(side)
        r = np.einsum("nji,nj->ni", R, hip - p)  # Rᵀ (h - p)
        r[:, 2] -= ah
        d = np.linalg.norm(r, axis=1)
        bad = ~((d <= self._reach + _REACH_EPS) & (d > self._inner + 1e-9))
        if np.any(bad):
            far = bad & (d > self._reach) & np.isfinite(d)
            if self.saturate and not np.any(bad & ~far):
                r[far] *= (self._reach / d[far])[:, None]
                d = np.where(far, self._reach, d)
            else:
                k = int(np.flatnonzero(bad)[0])
                try:
                    self._raise_reach(side, p[k], float(d[k]))
                except IKError as err:
                    raise IKError(f"sample {k} of {len(p)} ({int(bad.sum())} unreachable): {err}") from None
        q = self._branch_many(R, r, d, 1.0)
        lo, hi = self.lower[side], self.upper[side]
        out = (q < lo - _LIMIT_EPS) | (q > hi + _LIMIT_EPS)
        if np.any(out):
            rows = np.flatnonzero(out.any(axis=1))
            q_alt = self._branch_many(R[rows], r[rows], d[rows], -1.0)
            ok = ~((q_alt < lo - _LIMIT_EPS) | (q_alt > hi + _LIMIT_EPS)).any(axis=1)
            q[rows[ok]] = q_alt[ok]
            out[rows[ok]] = False
        if np.any(out):
            if self.saturate:
                return np.clip(q, lo, hi)
            k, j = (int(v) for v in np.argwhere(out)[0])
            raise IKError(
                f"sample {k} of {len(p)} ({int(out.any(axis=1).sum())} infeasible): {_fmt_target(side, p[k])}: "
                f"joint limit violated: {side}{LEG_JOINTS[j]} = {q[k, j]:.6f} rad outside [{lo[j]}, {hi[j]}] rad"
            )
        return q


# ---------------------------------------------------------------------------------------
# numerical (6.4.1)
# ---------------------------------------------------------------------------------------
class NumericalLegIK(LegIK):
    """Damped least-squares IK on Pinocchio's SE(3) error with random restarts (6.4.1).

    The fixed-base Pinocchio model (base_link = world, the other leg at zero) gives the sole
    placement ``M(q)`` and its Jacobian columns for the six joints of this leg.  Each
    iteration (Gauss-Newton with Levenberg damping λ)::

        e  = log6(M(q)⁻¹ M_d)                    (twist error in the sole frame, eq. of [49] ch. 4)
        J  = -Jlog6(M_d⁻¹ M(q)) J_sole,local(q)  (Jacobian of e)
        Δq = -Jᵀ (J Jᵀ + λ I)⁻¹ e,   q <- clip(q + Δq, q_min, q_max)

    until ``|e| < tolerance``.  If an attempt stalls (``max_iterations``) the solver restarts
    from a seeded random configuration inside the joint limits, like the thesis' repeated
    TRAC-IK calls ("all feasible configurations solved in under three iterations").  Targets
    farther than l_t + l_s from the hip fail at once; the joint limits always hold (projection).
    ``last_attempts`` holds the number of attempts the last :meth:`solve` used.
    """

    method = "numerical"
    position_tolerance = 1e-6
    orientation_tolerance = 1e-6

    def __init__(
        self,
        robot: RobotParams,
        kinematics: RobotKinematics | None = None,
        *,
        tolerance: float = 1e-10,
        max_iterations: int = 50,
        max_attempts: int = 10,
        damping: float = 1e-10,
        max_step: float = 0.5,
        seed: int = 0,
    ) -> None:
        super().__init__(robot)
        kin = kinematics if kinematics is not None else RobotKinematics(robot)
        self.tolerance = float(tolerance)
        self.max_iterations = int(max_iterations)
        self.max_attempts = int(max_attempts)
        self.damping = float(damping)
        self.max_step = float(max_step)
        self.seed = int(seed)
        self.last_attempts = 0
        self.last_iterations = 0
        # The fixed-base model (base_link = universe) of the whole robot; the other leg stays at
        # zero and only this leg's columns of the Jacobian are used.  (pin.buildReducedModel
        # would be neater but trips over the URDF's joint/link name clash "l_knee".)
        self._model: pin.Model = kin.fixed_model
        self._data: pin.Data = self._model.createData()
        self._leg: dict[str, tuple[np.ndarray, np.ndarray, int]] = {}
        for side in SIDES:
            jids = [self._model.getJointId(side + j) for j in LEG_JOINTS]
            qi = np.array([self._model.idx_qs[j] for j in jids])
            vi = np.array([self._model.idx_vs[j] for j in jids])
            fid = self._model.getFrameId(side + "sole", pin.FrameType.BODY)
            self._leg[side] = (qi, vi, int(fid))
        h = min(0.55, 0.9 * robot.stand_trunk_height())
        self.default_seed = {s: stand_pose(robot, h)[:6].copy() for s in SIDES}

    def _attempt(self, side: str, target: pin.SE3, q0: np.ndarray) -> tuple[np.ndarray, float, int]:
        model, data = self._model, self._data
        qi, vi, fid = self._leg[side]
        lo, hi = self.lower[side], self.upper[side]
        q = np.clip(np.asarray(q0, dtype=float), lo, hi)
        qfull = np.zeros(model.nq)
        tol2 = self.tolerance * self.tolerance
        eye = np.eye(6)
        err2 = math.inf
        for it in range(self.max_iterations):
            qfull[qi] = q
            pin.forwardKinematics(model, data, qfull)
            M = pin.updateFramePlacement(model, data, fid)
            dM = M.actInv(target)
            e = pin.log6(dM).vector
            err2 = float(e @ e)
            if err2 < tol2:
                return q, math.sqrt(err2), it
            J = pin.computeFrameJacobian(model, data, qfull, fid, pin.LOCAL)[:, vi]
            Je = -pin.Jlog6(dM.inverse()) @ J
            lam = self.damping + 1e-3 * err2
            dq = -Je.T @ np.linalg.solve(Je @ Je.T + lam * eye, e)
            n = float(np.max(np.abs(dq)))
            if n > self.max_step:
                dq *= self.max_step / n
            q = np.clip(q + dq, lo, hi)
        return q, math.sqrt(err2), self.max_iterations

    def solve(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        _check_side(side)
        R = np.asarray(R, dtype=float)
        p = np.asarray(p, dtype=float)
        if R.shape != (3, 3) or p.shape != (3,):
            raise IKError(f"target must be R (3, 3) and p (3,); got {R.shape} and {p.shape}")
        self._reach_check(side, R, p)
        target = pin.SE3(R, p)
        lo, hi = self.lower[side], self.upper[side]
        rng: np.random.Generator | None = None
        best: tuple[float, np.ndarray | None] = (math.inf, None)
        q0 = self.default_seed[side] if q_seed is None else np.asarray(q_seed, dtype=float)
        total_it = 0
        for attempt in range(self.max_attempts):
            if attempt > 0:
                if rng is None:
                    rng = np.random.default_rng(self.seed)
                q0 = rng.uniform(lo, hi)
                q0[3] = rng.uniform(max(lo[3], 0.05), hi[3])  # bent-forward knee branch
            q, err, it = self._attempt(side, target, q0)
            total_it += it
            if err < self.tolerance:
                self.last_attempts = attempt + 1
                self.last_iterations = total_it
                return q
            if err < best[0]:
                best = (err, q)
        self.last_attempts = self.max_attempts
        self.last_iterations = total_it
        q_best = best[1]
        at_limit = [
            f"{side}{LEG_JOINTS[i]}"
            for i in range(6)
            if q_best is not None and (abs(q_best[i] - lo[i]) < 1e-6 or abs(q_best[i] - hi[i]) < 1e-6)
        ]
        raise IKError(
            f"{_fmt_target(side, p)}: no solution within the joint limits after {self.max_attempts} "
            f"attempts (best SE(3) residual {best[0]:.3e}; joints at a limit: {at_limit or 'none'})"
        )

    def solve_many(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        """Sequential solves, each warm-started from the previous solution (trajectories)."""
        _check_side(side)
        R, p = _as_targets(R, p)
        out = np.empty((len(p), 6))
        seed = q_seed
        for k in range(len(p)):
            try:
                out[k] = self.solve(side, R[k], p[k], seed)
            except IKError as err:
                raise IKError(f"sample {k} of {len(p)}: {err}") from None
            seed = out[k]
        return out

    def refine(self, side: str, R: np.ndarray, p: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """One local DLS run from ``q0`` (no restarts); returns the best iterate."""
        q, _, _ = self._attempt(side, pin.SE3(np.asarray(R, float), np.asarray(p, float)), q0)
        return q


# ---------------------------------------------------------------------------------------
# sampling (6.4.3, Algorithm 1)
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SamplingSettings:
    """What the database is built from (part of its cache key).

    Joint-space region: ``hip_yaw``, ``hip_roll``, ``ankle_roll`` uniform in ±their half range,
    ``hip_pitch``, ``knee`` uniform in their ranges, and the *foot pitch* ``φ = q3 + q4 + q5``
    uniform in ±``foot_pitch`` (``q5 = φ - q3 - q4``; a unit-determinant shear of
    (q3, q4, q5), so the samples are still uniform in joint space, restricted to the walking
    workspace).  Samples with ankle pitch outside its limits or a sole position (relative to
    the hip point) outside ``workspace`` are rejected.  Ranges [rad], lengths [m].
    """

    n_samples: int = 250_000
    seed: int = 7
    resolution: float = 0.02  # cell edge [m]
    hip_yaw: float = 0.05
    hip_roll: float = 0.1
    ankle_roll: float = 0.1
    hip_pitch: tuple[float, float] = (-2.0, 1.2)
    knee: tuple[float, float] = (0.0, 2.6)
    foot_pitch: float = 0.75
    workspace: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = (
        (-0.38, 0.38),
        (-0.06, 0.06),
        (-0.71, -0.30),
    )
    w_t: float = 1.0  # eq. 6.7 translation weight [-]
    w_r: float | None = None  # eq. 6.7 rotation weight [m]; None: foot_length (see SamplingLegIK)
    candidates: int = 8  # kD-tree neighbours re-ranked by the exact eq. 6.7 distance


_DATABASES: dict[str, dict[tuple[int, int, int], _Cell]] = {}
"""Databases built in this process, by cache path (shared between SamplingLegIK instances)."""


def clear_memory_cache() -> None:
    """Forget the databases built in this process (the next SamplingLegIK reads the disk cache)."""
    _DATABASES.clear()


@dataclass
class _Cell:
    q: np.ndarray  # (n, 6) left-leg joints
    p: np.ndarray  # (n, 3) sole position relative to the hip point
    quat: np.ndarray  # (n, 4) sole orientation (x, y, z, w), w >= 0
    tree: cKDTree = field(repr=False)


class SamplingLegIK(LegIK):
    """Sampling-based IK database (thesis 6.4.3, Algorithm 1).

    Build (the joint samples are cached as ``.npz`` under ``$TMPDIR/heeltoe_ik_cache``, keyed
    by the URDF hash and the :class:`SamplingSettings`): draw ``n_samples`` seeded joint
    vectors of the left leg in the walking-workspace region, compute the sole pose by FK, and
    insert each pair (p, q) into the cell ``floor(p / resolution)`` of a dict of
    fixed-resolution cells (an octomap's leaf level); inside each cell a ``cKDTree`` over the 6-D keys::

        k = [w_t p, 2 w_r r],   r = MRP of the sole orientation (eq. 6.10)

    The factor 2 makes the key metric match eq. (6.7) with eq. (6.8) to first order: an MRP has
    ``|r| = tan(θ/4) ≈ θ/4`` while eq. (6.8) is ``θ/2``.  The tree's Euclidean norm of the key
    difference lies within a factor √2 of eq. (6.7)'s sum ``w_t |Δp| + w_r ρ_r``, so the
    ``candidates`` nearest keys are re-ranked with the exact eq. (6.7) and the best is returned.

    Default ``w_r = l_f`` [m]: ``w_r ρ_r = l_f θ / 2`` is the displacement of the toe (or heel)
    edge by the orientation error, comparable with the position error.

    Query: locate the target's cell; an empty or missing cell means "not in the reachable
    database" -> :class:`IKError` at once (the thesis' reachability test); else the nearest
    sample of that cell.  The raw answer is within the cell of the target, so
    ``|FK(q) - p| <= resolution √3`` (``position_tolerance``); its orientation error is
    whatever the sampling density gives (measured in the bench).  ``refine=True`` (what
    :func:`make_ik`, hence the planner, uses) takes the raw answer as the initial guess of one
    local damped-least-squares run (:class:`NumericalLegIK`), as the thesis does, which makes it
    exact to 1e-10 where the joint limits allow; in a trajectory (:meth:`solve_many`) a run that
    stalls is retried from the previous sample's solution, and a target in an empty cell takes
    as its seed the database's nearest sample (a kD-tree over all cells; the raw database
    refuses it: table 7.1's trunk sway puts the feet up to ~0.1 m sideways of the hips, beyond
    the sampled ±0.06 m workspace).  The planner checks FK(q) against the targets after any method.

    One database serves both legs: the right leg is the mirror image of the left through the
    xz plane (:func:`_mirror_pose`), which requires the sampled yaw/roll ranges to be
    symmetric (they are ± half ranges).
    """

    method = "sampling"

    def __init__(
        self,
        robot: RobotParams,
        settings: SamplingSettings | None = None,
        *,
        refine: bool = False,
        kinematics: RobotKinematics | None = None,
        cache_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        super().__init__(robot)
        self.settings = settings if settings is not None else SamplingSettings()
        s = self.settings
        if s.n_samples < 1 or s.resolution <= 0.0 or s.candidates < 1:
            raise IKError(
                f"sampling settings need n_samples >= 1, resolution > 0, candidates >= 1; got "
                f"{s.n_samples}, {s.resolution}, {s.candidates}"
            )
        self.w_t = float(s.w_t)
        self.w_r = float(s.w_r) if s.w_r is not None else float(robot.foot_length)
        self.position_tolerance = s.resolution * math.sqrt(3.0)
        self.orientation_tolerance = math.inf  # raw accuracy depends on the sample density
        self.refine = bool(refine)
        self._refiner = NumericalLegIK(robot, kinematics) if refine else None
        if self._refiner is not None:
            self.position_tolerance = 1e-6
            self.orientation_tolerance = 1e-6
        self.cache_dir = Path(cache_dir) if cache_dir else Path(os.environ.get("TMPDIR", "/tmp")) / "heeltoe_ik_cache"
        self.build_seconds = 0.0
        self.loaded_from_cache = False
        self._cells = self._load_or_build()
        self.n_cells = len(self._cells)
        self._global: tuple[np.ndarray, cKDTree] | None = None  # refine mode: seeds outside the cells

    # ---- database ----------------------------------------------------------------------
    def cache_key(self) -> str:
        """Hash of the URDF text, the settings and the weights (the cache file name)."""
        text = generate_urdf(self.robot) + repr(self.settings) + repr((self.w_t, self.w_r)) + _CACHE_VERSION
        return hashlib.sha1(text.encode()).hexdigest()[:16]

    def cache_path(self) -> Path:
        return self.cache_dir / f"sampling_ik_{self.robot.name}_{self.cache_key()}.npz"

    def _load_or_build(self) -> dict[tuple[int, int, int], _Cell]:
        """The cells from the cached joint samples if present, else sample (and cache) them.

        Only the joint samples are cached (``.npz``, no pickle): drawing them is the slow part
        (rejection sampling); FK, binning and the per-cell trees are rebuilt in ~0.1 s.
        """
        path = self.cache_path()
        memo = _DATABASES.get(str(path))
        if memo is not None:  # this process already built it: cells are read-only, share them
            self.loaded_from_cache = True
            return memo
        t0 = time.perf_counter()
        q: np.ndarray | None = None
        if path.is_file():
            try:
                with np.load(path, allow_pickle=False) as data:
                    q = np.asarray(data["q"], dtype=float)
                if q.shape != (self.settings.n_samples, 6) or not np.all(np.isfinite(q)):
                    q = None
            except Exception as err:  # noqa: BLE001 - any broken cache file is rebuilt
                _log.warning("sampling IK cache %s unreadable (%s); rebuilding", path, err)
                q = None
        self.loaded_from_cache = q is not None
        if q is None:
            q = self.sample_joints()
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(path.name + f".tmp{os.getpid()}.npz")
                np.savez(tmp, q=q)
                os.replace(tmp, path)
            except OSError as err:
                _log.warning("cannot write sampling IK cache %s: %s", path, err)
        cells = self.cells_from_samples(q)
        self.build_seconds = time.perf_counter() - t0
        _DATABASES[str(path)] = cells
        return cells

    def sample_joints(self) -> np.ndarray:
        """The seeded joint samples (n_samples, 6) of the left leg (Algorithm 1's loop)."""
        s = self.settings
        rng = np.random.default_rng(s.seed)
        lo, hi = self.lower["l_"], self.upper["l_"]

        def rng_range(a: float, b: float, i: int) -> tuple[float, float]:
            return max(a, lo[i]), min(b, hi[i])

        ranges = [
            rng_range(-s.hip_yaw, s.hip_yaw, 0),
            rng_range(-s.hip_roll, s.hip_roll, 1),
            rng_range(*s.hip_pitch, 2),
            rng_range(*s.knee, 3),
            (-s.foot_pitch, s.foot_pitch),  # φ, mapped to q5 below
            rng_range(-s.ankle_roll, s.ankle_roll, 5),
        ]
        for i in (0, 1, 5):
            if abs(ranges[i][0] + ranges[i][1]) > 1e-12:
                raise IKError(f"sampled range of {LEG_JOINTS[i]} {ranges[i]} must be symmetric (mirror)")
        a = np.array([r[0] for r in ranges])
        b = np.array([r[1] for r in ranges])
        ws = np.array(s.workspace)
        hip = self.geometry.hip_point("l_")
        kept: list[np.ndarray] = []
        n_kept = 0
        while n_kept < s.n_samples:
            m = max(1024, 3 * (s.n_samples - n_kept))
            u = a + (b - a) * rng.random((m, 6))
            u[:, 4] = u[:, 4] - u[:, 2] - u[:, 3]  # q5 = φ - q3 - q4
            ok = (u[:, 4] >= lo[4]) & (u[:, 4] <= hi[4])
            u = u[ok]
            _, p = self.geometry.fk_many("l_", u)
            rel = p - hip
            ok = np.all((rel >= ws[:, 0]) & (rel <= ws[:, 1]), axis=1)
            u = u[ok][: s.n_samples - n_kept]
            kept.append(u)
            n_kept += len(u)
        return np.concatenate(kept)

    def _keys(self, p_rel: np.ndarray, quat: np.ndarray) -> np.ndarray:
        return np.concatenate([self.w_t * p_rel, 2.0 * self.w_r * mrp_from_quat(quat)], axis=-1)

    def _cell_index(self, p_rel: np.ndarray) -> np.ndarray:
        return np.floor(p_rel / self.settings.resolution).astype(np.int64)

    def build(self) -> dict[tuple[int, int, int], _Cell]:
        """Algorithm 1 from scratch (no cache): sample, FK, insert into cells, kD-tree per cell."""
        return self.cells_from_samples(self.sample_joints())

    def cells_from_samples(self, q: np.ndarray) -> dict[tuple[int, int, int], _Cell]:
        """FK of the joint samples (n, 6), binned into cells with a kD-tree each."""
        R, p = self.geometry.fk_many("l_", q)
        p_rel = p - self.geometry.hip_point("l_")
        quat = quat_from_matrix_many(R)
        keys = self._keys(p_rel, quat)
        idx = self._cell_index(p_rel)
        order = np.lexsort((idx[:, 2], idx[:, 1], idx[:, 0]))
        idx_sorted = idx[order]
        change = np.flatnonzero(np.any(np.diff(idx_sorted, axis=0) != 0, axis=1)) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [len(order)]])
        cells: dict[tuple[int, int, int], _Cell] = {}
        for a, b in zip(starts, ends):
            sel = order[a:b]
            key = (int(idx_sorted[a, 0]), int(idx_sorted[a, 1]), int(idx_sorted[a, 2]))
            cells[key] = _Cell(q[sel].copy(), p_rel[sel].copy(), quat[sel].copy(), cKDTree(keys[sel]))
        return cells

    @property
    def n_samples(self) -> int:
        return int(sum(len(c.q) for c in self._cells.values()))

    # ---- queries -------------------------------------------------------------------------
    def _to_left(self, side: str, R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p_rel = p - self.geometry.hip_point(side)
        if side == "r_":
            return _mirror_pose(R, p_rel)
        return R, p_rel

    def _best(self, cell: _Cell, p_rel: np.ndarray, quat: np.ndarray) -> np.ndarray:
        """Indices (m,) into the cell of the eq. (6.7)-nearest sample for (m,) queries."""
        k = min(self.settings.candidates, len(cell.q))
        _, cand = cell.tree.query(self._keys(p_rel, quat), k=k)
        cand = np.asarray(cand).reshape(len(p_rel), k)
        rho = se3_distance(cell.p[cand], cell.quat[cand], p_rel[:, None, :], quat[:, None, :], self.w_t, self.w_r)
        return cand[np.arange(len(p_rel)), np.argmin(np.asarray(rho).reshape(len(p_rel), k), axis=1)]

    def _empty_cell_error(self, side: str, p: np.ndarray, cell: tuple[int, int, int]) -> IKError:
        return IKError(
            f"{_fmt_target(side, p)} is not in the reachable database: cell {cell} "
            f"(resolution {self.settings.resolution} m, relative to the hip) holds no sample"
        )

    def solve(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        _check_side(side)
        R = np.asarray(R, dtype=float)
        p = np.asarray(p, dtype=float)
        if R.shape != (3, 3) or p.shape != (3,):
            raise IKError(f"target must be R (3, 3) and p (3,); got {R.shape} and {p.shape}")
        Rl, pl = self._to_left(side, R, p)
        key = tuple(int(v) for v in self._cell_index(pl))
        cell = self._cells.get(key)  # type: ignore[arg-type]
        quat = quat_from_matrix(Rl)[None]
        if cell is None:
            seed = self._seed_near(pl, quat[0], key) if self._refiner is not None else None  # type: ignore[arg-type]
            if seed is None:
                raise self._empty_cell_error(side, p, key)  # type: ignore[arg-type]
            q = seed
        else:
            i = int(self._best(cell, pl[None], quat)[0])
            q = cell.q[i].copy()
        if side == "r_":
            q = _mirror_joints(q)
        if self._refiner is not None:
            q = self._refine_one(side, R, p, q, None)
        return q

    def _refine_one(self, side: str, R: np.ndarray, p: np.ndarray, q0: np.ndarray, q_prev: np.ndarray | None) -> np.ndarray:
        """The thesis' use of the database (6.4.3): its answer ``q0`` is the initial guess of a
        local numerical solve.  If that run stalls, the previous sample's solution ``q_prev`` (a
        trajectory's warm start) is tried; the best iterate is returned (the caller checks FK)."""
        assert self._refiner is not None
        q, err, _ = self._refiner._attempt(side, pin.SE3(R, p), q0)  # noqa: SLF001 - same module
        if err >= self._refiner.tolerance and q_prev is not None:
            q2, err2, _ = self._refiner._attempt(side, pin.SE3(R, p), q_prev)  # noqa: SLF001
            if err2 < err:
                q = q2
        return q

    def _seed_near(self, pl: np.ndarray, quat: np.ndarray, key: tuple[int, int, int]) -> np.ndarray | None:
        """For a target in an empty cell (refine mode only): the left-leg joints of the database
        sample whose key is nearest (one kD-tree over the whole database, built on first use),
        i.e. the closest pose the database holds, usually on its workspace's boundary; None if
        the database is empty.  ``key`` (the empty cell) is unused but kept for the message."""
        del key
        if self._global is None:
            cells = list(self._cells.values())
            if not cells:
                return None
            qs = np.concatenate([c.q for c in cells])
            keys = np.concatenate([self._keys(c.p, c.quat) for c in cells])
            self._global = (qs, cKDTree(keys))
        qs, tree = self._global
        _, i = tree.query(self._keys(pl[None], quat[None])[0])
        return qs[int(i)].copy()

    def solve_many(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        _check_side(side)
        R, p = _as_targets(R, p)
        Rl, pl = self._to_left(side, R, p)
        quat = quat_from_matrix_many(Rl)
        idx = self._cell_index(pl)
        out = np.empty((len(p), 6))
        uniq, inverse = np.unique(idx, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        for u in range(len(uniq)):
            key = (int(uniq[u, 0]), int(uniq[u, 1]), int(uniq[u, 2]))
            sel = np.flatnonzero(inverse == u)
            cell = self._cells.get(key)
            if cell is None:
                seeds = [self._seed_near(pl[k], quat[k], key) for k in sel] if self._refiner is not None else [None]
                missing = [int(k) for k, sd in zip(sel, seeds) if sd is None]
                if missing:
                    k = missing[0]
                    raise IKError(f"sample {k} of {len(p)}: {self._empty_cell_error(side, p[k], key)}")
                out[sel] = np.array(seeds)
                continue
            out[sel] = cell.q[self._best(cell, pl[sel], quat[sel])]
        if side == "r_":
            out = _mirror_joints(out)
        if self._refiner is not None:
            prev: np.ndarray | None = None
            for k in range(len(p)):
                out[k] = self._refine_one(side, R[k], p[k], out[k], prev)
                prev = out[k]
        return out


# ---------------------------------------------------------------------------------------
def make_ik(method: str, robot: RobotParams, **options: Any) -> LegIK:
    """The leg IK solver named ``method`` (``analytic`` | ``numerical`` | ``sampling``).

    ``options`` go to the solver's constructor (e.g. ``saturate=True`` for analytic,
    ``refine=False`` or ``settings=SamplingSettings(...)`` for sampling).  Sampling refines by
    default (``refine=True``): the thesis (6.4.3) uses the database answer as the initial guess
    of a numerical solve; the raw answer is up to a cell diagonal (35 mm) and ~0.3 rad off.
    """
    if method == "analytic":
        return AnalyticLegIK(robot, **options)
    if method == "numerical":
        return NumericalLegIK(robot, **options)
    if method == "sampling":
        options.setdefault("refine", True)  # the thesis: the database answer is the initial guess
        return SamplingLegIK(robot, **options)
    raise IKError(f"ik method {method!r} must be one of {IK_METHODS}")


def walking_like_targets(
    robot: RobotParams, side: str, n: int, seed: int = 0, lateral: float = 0.02
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` seeded sole targets (R (n,3,3), p (n,3)) in base_link like those of a walk.

    Hip (base_link) height h ∈ [0.5, 0.65] m above the ground; foot under, ahead of or behind
    the hip (x ∈ [-0.3, 0.3] m), ``lateral`` [m] of sideways offset at most; foot pitch
    ∈ [-40°, 40°] (toe up / heel up) resting on its heel or toe edge (so the ankle rises by
    ``-heel_offset sin|θ|`` or ``toe_offset sin θ``), plus a swing lift ∈ [0, 0.05] m.  Only
    poses the analytic IK reaches with the knee bent by at least 0.05 rad are kept.
    """
    _check_side(side)
    rng = np.random.default_rng(seed)
    ik = AnalyticLegIK(robot)
    hip = robot.hip_offsets[side]
    Rs: list[np.ndarray] = []
    ps: list[np.ndarray] = []
    while sum(len(x) for x in ps) < n:
        m = 2 * n
        h = rng.uniform(0.5, 0.65, m)
        x = rng.uniform(-0.3, 0.3, m)
        y = rng.uniform(-lateral, lateral, m)
        pitch = rng.uniform(-math.radians(40.0), math.radians(40.0), m)
        edge = np.where(pitch < 0.0, robot.heel_offset, robot.toe_offset)
        lift = np.sin(pitch) * edge + rng.uniform(0.0, 0.05, m)
        R = rot_y_many(pitch)
        p = np.stack([hip[0] + x, hip[1] + y, -h + lift], axis=1)
        ok = np.zeros(m, dtype=bool)
        for k in range(m):
            try:
                q = ik.solve(side, R[k], p[k])
                ok[k] = q[3] > 0.05
            except IKError:
                pass
        Rs.append(R[ok])
        ps.append(p[ok])
    return np.concatenate(Rs)[:n], np.concatenate(ps)[:n]


__all__ = [
    "IK_METHODS",
    "IKError",
    "LegIK",
    "AnalyticLegIK",
    "NumericalLegIK",
    "SamplingLegIK",
    "SamplingSettings",
    "make_ik",
    "clear_memory_cache",
    "mrp_from_quat",
    "quat_from_mrp",
    "quaternion_log_distance",
    "quaternion_inner_distance",
    "quaternion_chordal_distance",
    "se3_distance",
    "walking_like_targets",
]
