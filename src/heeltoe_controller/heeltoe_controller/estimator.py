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
measured joints, thesis eq. (2.5)-(2.7) generalised by :mod:`heeltoe_planner.kinematics`),
averaged with the weights ``F_z,i`` over the feet loaded at both ticks; a pivot that switches
edge is used once more for the tick of the switch (it was still one tick ago). With no foot
loaded the position is held. (``INCREMENTAL = False``: absolute anchors, the pivots' positions
in odom fixed at touchdown and averaged; the load transfer between slightly inconsistent anchors
then drags the estimate: table 7.1, 12 steps, ideal sensors, in process: drift 10.8 mm and ZMP
RMS 32 / 21 mm, against 4.9 mm and 17.5 / 10.6 mm incrementally.)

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

from heeltoe_msgs_py.contract import SIDES
from heeltoe_msgs_py.robot import RobotParams
from heeltoe_msgs_py.rotations import rotation_matrix_from_quat
from heeltoe_msgs_py.types import Observation

INCREMENTAL = True  # position from the per-tick motion of each loaded pivot (else: absolute anchors)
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
        self._edges = (np.array([robot.heel_offset, 0.0, 0.0]), np.array([robot.toe_offset, 0.0, 0.0]))
        self.reset()

    def configure(self, dt: float, contact_force: float) -> None:
        """New tick period / contact threshold (a live parameter change: the state is kept)."""
        self.dt = float(dt)
        self.contact_force = float(contact_force)
        self.alpha = min(1.0, self.dt / self.orientation_time)

    def reset(self) -> None:
        """Forget the state: the next :meth:`update` initialises (a new episode)."""
        self.R: np.ndarray | None = None
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.w = np.zeros(3)
        self._yaw0 = np.eye(3)
        self._anchor: list[np.ndarray | None] = [None, None]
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
        q = np.asarray(obs.q, dtype=float)
        R_imu = rotation_matrix_from_quat(obs.imu_orientation)
        gyro = np.asarray(obs.imu_angular_velocity, dtype=float)
        legs = [self._fk(side, q[6 * i : 6 * i + 6]) for i, side in enumerate(SIDES)]
        fz = np.array([float(obs.wrench_l.force[2]), float(obs.wrench_r.force[2])])
        if self.R is None:
            # odom as the sim defines it: the IMU's yaw at the start removed, soles' midpoint at 0
            yaw = math.atan2(R_imu[1, 0], R_imu[0, 0])
            c, s = math.cos(yaw), math.sin(yaw)
            self._yaw0 = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
            self.R = self._yaw0 @ R_imu
            mid = 0.5 * (self.R @ legs[0][1] + self.R @ legs[1][1])
            self.p = -mid
            self.t = obs.t
            self._reanchor(legs, fz, set_all=True)
            self._prev = (self.R, legs)
            return self.R.copy(), self.p.copy()
        R_meas = self._yaw0 @ R_imu
        R_pred = self.R @ so3_exp(gyro * self.dt)
        R = R_pred @ so3_exp(self.alpha * so3_log(R_pred.T @ R_meas))
        self.R = R
        num = np.zeros(3)
        den = 0.0
        R_prev, legs_prev = self._prev
        for i in range(2):
            a = self._anchor[i]
            if a is None or fz[i] <= self.contact_force:
                continue
            # the pivot anchored so far (if the other edge has just become the lower one, this
            # tick still uses the old: it was still one tick ago; re-anchored below)
            piv = self._pivot[i]
            if INCREMENTAL:
                # the base moves by the opposite of the (still) pivot's motion seen from the base
                num += fz[i] * (self.p + R_prev @ self._pivot_point(legs_prev[i], piv) - R @ self._pivot_point(legs[i], piv))
            else:
                num += fz[i] * (a - R @ self._pivot_point(legs[i], piv))
            den += fz[i]
        p_old = self.p
        if den > 0.0:
            self.p = num / den
        self._prev = (R, legs)
        t_prev = self.t
        self.t = obs.t
        if t_prev is not None and obs.t > t_prev:
            self.v = (self.p - p_old) / (obs.t - t_prev)
        self.w = R @ gyro
        self._reanchor(legs, fz)
        return self.R.copy(), self.p.copy()

    # ---- internals ----------------------------------------------------------------------------
    def _pivot_index(self, R: np.ndarray, leg: tuple[np.ndarray, np.ndarray]) -> int:
        """0 = heel edge, 1 = toe edge: the lower of the two in odom."""
        Rs = R @ leg[0]
        return 1 if Rs[2, 0] < 0.0 else 0  # sole x axis pointing down: the toe is lower

    def _pivot_point(self, leg: tuple[np.ndarray, np.ndarray], piv: int) -> np.ndarray:
        Rs, ps = leg
        return ps + Rs @ self._edges[piv]

    def _reanchor(self, legs: list[tuple[np.ndarray, np.ndarray]], fz: np.ndarray, set_all: bool = False) -> None:
        assert self.R is not None
        for i in range(2):
            if fz[i] <= self.contact_force and not set_all:
                self._anchor[i] = None
                self._pivot[i] = -1
                continue
            piv = self._pivot_index(self.R, legs[i])
            if set_all or self._anchor[i] is None or piv != self._pivot[i]:
                self._anchor[i] = self.p + self.R @ self._pivot_point(legs[i], piv)
                self._pivot[i] = piv
