"""Trunk state estimator (issue #16): the base pose in ``odom`` from the IMU, the joint encoders
and the ankle force-torque sensors only -- no ground truth.  ROS-free.

Orientation: a complementary filter on SO(3).  The gyro ω (base_link axes) propagates
``R⁻ = R exp([ω]× T)``; the IMU's own orientation output R_imu (its attitude filter's) pulls it
back with the gain ``α = T / τ``: ``R = R⁻ exp(α log(R⁻ᵀ R_imu))`` -- the high-passed gyro and the
low-passed absolute orientation (Mahony et al., "Nonlinear complementary filters on the special
orthogonal group", IEEE TAC 2008, in its passive form).

Position: contact-aided leg odometry. A foot whose ankle sensor reads ``F_z`` above the contact
threshold is in contact, and its PIVOT does not move in ``odom``: the lower of its heel and toe
edge centres (``heel_offset`` / ``toe_offset`` along the sole x axis at the sole plane) -- the
edge it rolls over at heel strike and toe-off, and for a flat foot either (both are still). Each
tick the base moves by what each loaded foot's pivot says, ``Δp_i = R⁻ p_piv,i^base(q⁻) - R
p_piv,i^base(q)`` (the pivot seen from the base at the previous and this tick, leg FK of the
measured joints, thesis eq. (2.5)-(2.7) generalised by :mod:`heeltoe_model.kinematics`),
averaged with the weights ``F_z,i`` over the feet loaded at both ticks; a pivot that switches
edge is used once more for the tick of the switch (it was still one tick ago). With no foot
loaded the position is held. (``INCREMENTAL = False``: absolute anchors, the pivots' positions
in odom fixed at touchdown and averaged; the load transfer between slightly inconsistent anchors
then drags the estimate: table 7.1, 12 steps, ideal sensors, in process: drift 10.8 mm and ZMP
RMS 32 / 21 mm, against 4.9 mm and 17.5 / 10.6 mm incrementally.)

Ground correction (``GROUND_TIME``): the odometry's z is open loop -- every tick a loaded pivot
really moves is integrated as base motion: on a soft contact the pivot sinks as the foot loads
and rises as it unloads, and a level foot's "lower edge" flips between heel and toe as it rocks
by a few hundredths of a degree.  On MuJoCo's contacts this drifted z by -0.4 mm per step (-4.7 mm
over table 7.1; PyBullet's stiffer contacts: ~0.1 mm), and the swing heel, placed through the
estimated trunk, struck late (the heel hovered ~1 mm above the ground at the planned strike).
So the flat-ground assumption the initialisation already makes (soles on z = 0) is kept up:
while a loaded foot's sole is level (its x and y axes within ``FLAT_PITCH`` of horizontal in the
estimated orientation) the F_z-weighted height of the level soles' origins is pulled to 0 with
the gain ``dt / GROUND_TIME`` (first order, τ = 0.1 s).  x and y stay pure odometry.

Initialisation (first tick of an episode): yaw 0 apart from the IMU's, and the base placed so
that the midpoint of the two soles is the ``odom`` origin on z = 0 -- the sim's definition of
``odom`` at reset (:mod:`heeltoe_sim.backend`), so the estimate and the ground truth start
together and their difference is the estimator's drift.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from heeltoe_model.robot import RobotParams
from heeltoe_msgs_py.contract import SIDES
from heeltoe_msgs_py.types import Observation

INCREMENTAL = True  # position from the per-tick motion of each loaded pivot (else: absolute anchors)
GROUND_TIME = 0.1  # [s] time constant pulling z so that loaded flat soles sit on z = 0 (None: off)
FLAT_PITCH = math.radians(2.0)  # [rad] a loaded sole this close to level is "flat" (on the ground)
FkFn = Callable[[str, np.ndarray], tuple[np.ndarray, np.ndarray]]


def so3_exp(rv: np.ndarray) -> np.ndarray:
    """exp([rv]×) (Rodrigues)."""
    th = float(np.linalg.norm(rv))
    K = np.array([[0.0, -rv[2], rv[1]], [rv[2], 0.0, -rv[0]], [-rv[1], rv[0], 0.0]])
    if th < 1e-9:
        return np.eye(3) + K
    K = K / th
    return np.eye(3) + math.sin(th) * K + (1.0 - math.cos(th)) * (K @ K)


def so3_log(R: np.ndarray) -> np.ndarray:
    """The rotation vector of ``R`` (|angle| < π)."""
    c = max(-1.0, min(1.0, 0.5 * (float(np.trace(R)) - 1.0)))
    th = math.acos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-9:
        return 0.5 * w
    return w * (th / (2.0 * math.sin(th)))


def quat_from_rotation(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of the rotation matrix ``R`` (Shepperd's method)."""
    tr = float(np.trace(R))
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = np.array([(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1e-12, 1.0 + R[i, i] - R[j, j] - R[k, k]))
        q = np.zeros(4)
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
        q[3] = (R[k, j] - R[j, k]) / s
    return q / np.linalg.norm(q)


def yaw_free(R: np.ndarray) -> np.ndarray:
    """``R`` with its yaw (about odom z) removed."""
    yaw = math.atan2(R[1, 0], R[0, 0])
    c, s = math.cos(-yaw), math.sin(-yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ R


# ---- scalar 3x3 algebra for the per-tick update (row-major 9-tuples; numpy's per-call overhead
# on 3-vectors was ~80 % of the update: 130-180 µs per tick, against ~30 µs for this form) ------
M9 = tuple[float, float, float, float, float, float, float, float, float]
V3 = tuple[float, float, float]


def _m9(R: np.ndarray) -> M9:
    return tuple(R.ravel().tolist())


def _mul(A: M9, B: M9) -> M9:
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = B
    return (a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8,
            a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8,
            a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8)


def _mul_t(A: M9, B: M9) -> M9:
    """Aᵀ B."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    return _mul((a0, a3, a6, a1, a4, a7, a2, a5, a8), B)


def _mv(A: M9, v: V3) -> V3:
    x, y, z = v
    return (A[0] * x + A[1] * y + A[2] * z, A[3] * x + A[4] * y + A[5] * z, A[6] * x + A[7] * y + A[8] * z)


def _exp9(x: float, y: float, z: float) -> M9:
    """exp([v]×) (Rodrigues), as :func:`so3_exp`."""
    th = math.sqrt(x * x + y * y + z * z)
    if th < 1e-9:
        return (1.0, -z, y, z, 1.0, -x, -y, x, 1.0)
    a = math.sin(th) / th
    b = (1.0 - math.cos(th)) / (th * th)
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    return (1.0 - b * (yy + zz), -a * z + b * xy, a * y + b * xz,
            a * z + b * xy, 1.0 - b * (xx + zz), -a * x + b * yz,
            -a * y + b * xz, a * x + b * yz, 1.0 - b * (xx + yy))


def _log9(R: M9) -> V3:
    """The rotation vector of ``R`` (|angle| < π), as :func:`so3_log`."""
    c = max(-1.0, min(1.0, 0.5 * (R[0] + R[4] + R[8] - 1.0)))
    th = math.acos(c)
    wx, wy, wz = R[7] - R[5], R[2] - R[6], R[3] - R[1]
    k = 0.5 if th < 1e-9 else th / (2.0 * math.sin(th))
    return (k * wx, k * wy, k * wz)


def _quat9(q_xyzw: np.ndarray) -> M9:
    """The rotation matrix of a quaternion (x, y, z, w), normalised (as
    :func:`heeltoe_model.rotations.rotation_matrix_from_quat`)."""
    x, y, z, w = q_xyzw.tolist() if isinstance(q_xyzw, np.ndarray) else (float(v) for v in q_xyzw)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n == 0.0 or not math.isfinite(n):
        raise ValueError(f"quaternion {tuple(q_xyzw)} has no rotation (norm {n})")
    x, y, z, w = x / n, y / n, z / n, w / n
    return (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y))


Leg = tuple[M9, V3]  # a sole pose in base_link: R (row-major), p


class TrunkEstimator:
    """See the module docstring.  ``fk(side, q6) -> (R, p)``: the sole pose in base_link."""

    def __init__(self, robot: RobotParams, fk: FkFn, dt: float, *, contact_force: float = 20.0,
                 orientation_time: float = 0.1) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"estimator dt = {dt!r} must be > 0 [s]")
        if not (math.isfinite(orientation_time) and orientation_time >= dt):
            raise ValueError(f"estimator orientation_time = {orientation_time!r} must be >= dt = {dt} [s]")
        self.robot = robot
        self._fk = fk
        self.orientation_time = float(orientation_time)
        self.configure(dt, contact_force)
        self.last_us = 0.0  # [µs] the cost of the last update (wall clock)
        self._offsets = (float(robot.heel_offset), float(robot.toe_offset))  # heel / toe edge along the sole x
        self.reset()

    def configure(self, dt: float, contact_force: float) -> None:
        """New tick period / contact threshold (a live parameter change: the state is kept)."""
        self.dt = float(dt)
        self.contact_force = float(contact_force)
        self.alpha = min(1.0, self.dt / self.orientation_time)
        self.ground_gain = 0.0 if GROUND_TIME is None else min(1.0, self.dt / GROUND_TIME)
        self._flat = math.sin(FLAT_PITCH)

    def reset(self) -> None:
        """Forget the state: the next :meth:`update` initialises (a new episode)."""
        self.R: np.ndarray | None = None
        self._R9: M9 | None = None
        self._p3: V3 = (0.0, 0.0, 0.0)
        self._yaw9: M9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.w = np.zeros(3)
        self._yaw0 = np.eye(3)
        self._anchor: list[V3 | None] = [None, None]
        self._pivot = [-1, -1]
        self.t: float | None = None

    def update(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """(R, p): the base_link pose in odom for the observation ``obs``."""
        tic = time.perf_counter()
        try:
            return self._update(obs)
        finally:
            self.last_us = (time.perf_counter() - tic) * 1e6

    def _update(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        q = obs.q
        if not (isinstance(q, np.ndarray) and q.dtype == np.float64):
            q = np.array([float(v) for v in q])
        R_imu = _quat9(obs.imu_orientation)
        w_imu = obs.imu_angular_velocity
        gx, gy, gz = w_imu.tolist() if isinstance(w_imu, np.ndarray) else (float(v) for v in w_imu)
        fk = self._fk
        # the slices of obs.q itself: the controller's FK of the same tick finds them cached
        # (heeltoe_controller.fk_cache); fk reads them as Python floats, as the lists before
        R0, p0 = fk(SIDES[0], q[0:6])
        R1, p1 = fk(SIDES[1], q[6:12])
        legs: list[Leg] = [(tuple(R0.ravel().tolist()), tuple(p0.tolist())),
                           (tuple(R1.ravel().tolist()), tuple(p1.tolist()))]
        fz = (float(obs.wrench_l.force[2]), float(obs.wrench_r.force[2]))
        if self._R9 is None:
            # odom as the sim defines it: the IMU's yaw at the start removed, soles' midpoint at 0
            yaw = math.atan2(R_imu[3], R_imu[0])
            c, s = math.cos(yaw), math.sin(yaw)
            self._yaw9 = (c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0)
            self._yaw0 = np.array(self._yaw9).reshape(3, 3)
            R = _mul(self._yaw9, R_imu)
            a, b = _mv(R, legs[0][1]), _mv(R, legs[1][1])
            self._p3 = (-0.5 * (a[0] + b[0]), -0.5 * (a[1] + b[1]), -0.5 * (a[2] + b[2]))
            self._set(R)
            self.t = obs.t
            self._reanchor(legs, fz, set_all=True)
            self._prev = (R, legs)
            return self.R.copy(), self.p.copy()  # type: ignore[union-attr]
        R_meas = _mul(self._yaw9, R_imu)
        dt = self.dt
        R_pred = _mul(self._R9, _exp9(gx * dt, gy * dt, gz * dt))
        lx, ly, lz = _log9(_mul_t(R_pred, R_meas))
        al = self.alpha
        R = _mul(R_pred, _exp9(al * lx, al * ly, al * lz))
        nx = ny = nz = 0.0
        den = 0.0
        R_prev, legs_prev = self._prev
        px, py, pz = self._p3
        for i in range(2):
            anchor = self._anchor[i]
            if anchor is None or fz[i] <= self.contact_force:
                continue
            # the pivot anchored so far (if the other edge has just become the lower one, this
            # tick still uses the old: it was still one tick ago; re-anchored below)
            piv = self._pivot[i]
            now = _mv(R, self._pivot_point(legs[i], piv))
            f = fz[i]
            if INCREMENTAL:
                # the base moves by the opposite of the (still) pivot's motion seen from the base
                was = _mv(R_prev, self._pivot_point(legs_prev[i], piv))
                nx += f * (px + was[0] - now[0])
                ny += f * (py + was[1] - now[1])
                nz += f * (pz + was[2] - now[2])
            else:
                nx += f * (anchor[0] - now[0])
                ny += f * (anchor[1] - now[1])
                nz += f * (anchor[2] - now[2])
            den += f
        p_old = self._p3
        if den > 0.0:
            self._p3 = (nx / den, ny / den, nz / den)
            if self.ground_gain > 0.0:
                self._p3 = self._ground(R, legs, fz)
        self._prev = (R, legs)
        self._set(R)
        t_prev = self.t
        self.t = obs.t
        if t_prev is not None and obs.t > t_prev:
            h = 1.0 / (obs.t - t_prev)
            self.v = np.array([(self._p3[0] - p_old[0]) * h, (self._p3[1] - p_old[1]) * h, (self._p3[2] - p_old[2]) * h])
        self.w = np.array(_mv(R, (gx, gy, gz)))
        self._reanchor(legs, fz)
        return self.R.copy(), self.p.copy()  # type: ignore[union-attr]

    # ---- internals ----------------------------------------------------------------------------
    def _ground(self, R: M9, legs: list[Leg], fz: tuple[float, float]) -> V3:
        """``_p3`` with z pulled towards the flat ground: the F_z-weighted height of the loaded,
        level soles' origins (the sole plane under the ankle) in odom is driven to 0 with the
        gain ``dt / GROUND_TIME`` (the odometry's z is otherwise open-loop: every tick a loaded
        pivot moves -- it sinks into a soft contact as it loads and rises as it unloads, or the
        lower edge of a level foot switches -- is integrated as base motion)."""
        px, py, pz = self._p3
        num = den = 0.0
        for i in range(2):
            if fz[i] <= self.contact_force:
                continue
            Rs, ps = legs[i]
            # the sole x axis' z in odom, (R Rs)[2, 0], and its y axis' z, (R Rs)[2, 1]
            sx = R[6] * Rs[0] + R[7] * Rs[3] + R[8] * Rs[6]
            sy = R[6] * Rs[1] + R[7] * Rs[4] + R[8] * Rs[7]
            if abs(sx) > self._flat or abs(sy) > self._flat:
                continue
            num += fz[i] * (pz + R[6] * ps[0] + R[7] * ps[1] + R[8] * ps[2])
            den += fz[i]
        if den <= 0.0:
            return self._p3
        return (px, py, pz - self.ground_gain * num / den)

    def _set(self, R: M9) -> None:
        """The state as the public numpy attributes ``R`` and ``p``."""
        self._R9 = R
        self.R = np.array(R).reshape(3, 3)
        self.p = np.array(self._p3)

    @staticmethod
    def _pivot_index(R: M9, leg: Leg) -> int:
        """0 = heel edge, 1 = toe edge: the lower of the two in odom."""
        Rs = leg[0]
        # (R Rs)[2, 0]: the sole x axis' z in odom; pointing down: the toe is lower
        return 1 if R[6] * Rs[0] + R[7] * Rs[3] + R[8] * Rs[6] < 0.0 else 0

    def _pivot_point(self, leg: Leg, piv: int) -> V3:
        """The heel (0) or toe (1) edge centre in base_link: ``p_s + R_s (offset, 0, 0)``."""
        Rs, ps = leg
        off = self._offsets[piv]
        return (ps[0] + Rs[0] * off, ps[1] + Rs[3] * off, ps[2] + Rs[6] * off)

    def _reanchor(self, legs: list[Leg], fz: tuple[float, float], set_all: bool = False) -> None:
        R = self._R9
        assert R is not None
        for i in range(2):
            if fz[i] <= self.contact_force and not set_all:
                self._anchor[i] = None
                self._pivot[i] = -1
                continue
            piv = self._pivot_index(R, legs[i])
            if set_all or self._anchor[i] is None or piv != self._pivot[i]:
                w = _mv(R, self._pivot_point(legs[i], piv))
                self._anchor[i] = (self._p3[0] + w[0], self._p3[1] + w[1], self._p3[2] + w[2])
                self._pivot[i] = piv
