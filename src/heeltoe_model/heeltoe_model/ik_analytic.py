"""Closed-form leg IK (thesis 6.4.2): :class:`AnalyticLegIK`.

The hip's three axes meet at the hip point and the ankle's two at the ankle point (a
Pieper-type 6R chain), so the knee follows from the hip-ankle distance (law of cosines), the
ankle joints from the sole-to-ankle direction and the hip joints from the remaining rotation;
the class docstring derives each step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from heeltoe_model.ik_common import _LIMIT_EPS, _REACH_EPS, IKError, LegIK, _as_targets, _fmt_target
from heeltoe_model.joints import LEG_JOINTS, SIDES
from heeltoe_model.robot import RobotParams


class AnalyticLegIK(LegIK):
    """Closed-form leg IK (thesis 6.4.2, derived here in full).

    Chain (see :mod:`heeltoe_model.kinematics`): ``R = Rz(q1) Rx(q2) Ry(q3 + q4 + q5) Rx(q6)``,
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
        return self.solve_many_flagged(side, R, p)[0]

    def solve_many_flagged(self, side: str, R: Any, p: Any) -> tuple[np.ndarray, bool]:
        """:meth:`solve_many` and whether ``saturate`` changed any sample (False: the answer is
        bit for bit that of a solver without ``saturate`` on the same model, see :meth:`same_model`)."""
        R, p = _as_targets(side, R, p)
        saturated = False
        ah = self._ah
        hip = self.geometry.hip_point(side)
        r = np.einsum("nji,nj->ni", R, hip - p)  # Rᵀ (h - p)
        r[:, 2] -= ah
        d = np.linalg.norm(r, axis=1)
        bad = ~((d <= self._reach + _REACH_EPS) & (d > self._inner + 1e-9))
        if np.any(bad):
            far = bad & (d > self._reach) & np.isfinite(d)
            if self.saturate and not np.any(bad & ~far):
                saturated = True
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
                return np.clip(q, lo, hi), True
            k, j = (int(v) for v in np.argwhere(out)[0])
            raise IKError(
                f"sample {k} of {len(p)} ({int(out.any(axis=1).sum())} infeasible): {_fmt_target(side, p[k])}: "
                f"joint limit violated: {side}{LEG_JOINTS[j]} = {q[k, j]:.6f} rad outside [{lo[j]}, {hi[j]}] rad"
            )
        return q, saturated

    def same_model(self, other: Any) -> bool:
        """True if ``other`` is an AnalyticLegIK of the same legs and joint limits (``saturate``
        aside): both then compute the same joint angles for targets neither saturates."""
        return (
            type(other) is type(self)
            and (self._lt, self._ls, self._ah) == (other._lt, other._ls, other._ah)
            and all(
                np.array_equal(self.geometry.hip_point(s), other.geometry.hip_point(s))
                and np.array_equal(self.lower[s], other.lower[s])
                and np.array_equal(self.upper[s], other.upper[s])
                for s in SIDES
            )
        )
