"""The plan as the controller sees it: what the planner's three topics carry.
``/heeltoe_planner/joint_trajectory`` gives t (N,), q (N, 12), dq (N, 12);
``/heeltoe_planner/zmp_reference`` gives the reference ZMP (N, 2) in odom;
``/heeltoe_planner/com_reference`` gives the trunk (base_link) pose: position (N, 3) and
orientation (N, 4) (x, y, z, w) in odom.

From these :class:`ReferenceTrajectory` derives everything else by kinematics:

* planned sole poses in odom: ``T_odom_sole = T_odom_trunk ∘ leg_fk(q)`` (trunk pose ∘ FK);
* the foot masses of the three-mass model (the thesis' centre of foot, eq. 2.7: the ankle
  point, ``ankle_height`` above the sole) and their accelerations;
* trunk velocity and acceleration: the planner's own discrete derivatives at the samples
  (:func:`heeltoe_model.finite_difference.first_difference` / ``second_difference``, the operators
  its trunk boundary-value problem is exact for; a smoothing spline would blur the
  acceleration jumps the three-mass trunk has wherever the ZMP reference has a kink);
* contact (a foot touches when its lowest sole edge -- heel or toe -- is within
  ``CONTACT_TOLERANCE`` of z = 0) and the support foot (the only one in contact; in double
  support the one nearer the reference ZMP);
* p_sup^base, p_sw^base: support and swing foot positions relative to the base (odom axes,
  eq. 5.2), the quantities eq. (5.10)'s F[k] is written in.

Interpolation at any t (the controller rate may differ from the plan's sample time): joints by
cubic Hermite through (q, dq) (C¹, matches both), trunk position by cubic Hermite through the
sample velocities, trunk velocity and acceleration linearly, orientation by normalised linear
quaternion interpolation, ZMP linearly.  Before the first and after the last
sample the trajectory holds that sample (the stand pose) with zero velocity and acceleration.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from heeltoe_controller.preview_control import three_mass_zmp
from heeltoe_controller.reference_grid import ReferenceGrid, ReferenceSample
from heeltoe_model.robot import RobotParams
from heeltoe_msgs_py.contract import SIDES

CONTACT_TOLERANCE = 2e-3  # [m] a sole edge this close to z = 0 touches the ground


class ReferenceTrajectoryError(ValueError):
    """The plan arrays are inconsistent or malformed (the message says which and why)."""


def rotation_matrices_from_quats(q_xyzw: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices of (N, 4) quaternions (x, y, z, w), normalised first."""
    q = np.asarray(q_xyzw, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def _check(name: str, arr: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    a = np.asarray(arr, dtype=float)
    if a.shape != shape:
        raise ReferenceTrajectoryError(f"{name} has shape {a.shape}, expected {shape}")
    if not np.all(np.isfinite(a)):
        bad = np.flatnonzero(~np.isfinite(a.ravel()))[:5]
        raise ReferenceTrajectoryError(f"{name} has non-finite values (flat index {bad.tolist()})")
    return a


class ReferenceTrajectory:
    """A plan from its topic arrays; see the module docstring.

    ``trunk_model``: the trunk model that produced the plan (``whole_body`` | ``three_mass``; the
    controller node sets it from the joint trajectory's ``header.frame_id``; "" = not said, as
    for :meth:`from_plan`, whose callers pair plans and models on purpose, e.g. the ideal world).

    Args:
        robot: the robot model (masses, foot geometry).
        t: (N,) sample times [s], strictly increasing (plan time, 0 = start of the walk).
        q, dq: (N, 12) joints [rad] / [rad/s] in JOINT_NAMES order.
        zmp: (N, 2) reference ZMP in odom [m] (a (N, 3) Path position is accepted; z dropped).
        trunk_pos: (N, 3) base_link position in odom [m].
        trunk_quat: (N, 4) base_link orientation (x, y, z, w).
        kinematics: an object with ``leg_fk_many(side, q6 (N,6)) -> (R, p)`` (default: a new
            :class:`heeltoe_model.kinematics.RobotKinematics`).
    """

    trunk_model: str = ""
    plan_seq: int | None = None  # the planner's sequence number (heeltoe_msgs_py.plan_id), None: not said
    splice_time: float | None = None  # a plan update: the plan time [s] at which it continues the running plan

    def __init__(
        self,
        robot: RobotParams,
        t: np.ndarray,
        q: np.ndarray,
        dq: np.ndarray,
        zmp: np.ndarray,
        trunk_pos: np.ndarray,
        trunk_quat: np.ndarray,
        kinematics: object | None = None,
    ) -> None:
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise ReferenceTrajectoryError(f"t has shape {t.shape}, expected (N,) with N >= 1")
        n = t.size
        self.t = _check("t", t, (n,))
        if n > 1 and not np.all(np.diff(t) > 0.0):
            k = int(np.flatnonzero(np.diff(t) <= 0.0)[0])
            raise ReferenceTrajectoryError(f"t is not strictly increasing at sample {k + 1}")
        self.q = _check("q", q, (n, 12))
        lower, upper = robot.joint_position_bounds()
        tol = 1e-6
        outside = np.argwhere((self.q < lower - tol) | (self.q > upper + tol))
        if outside.size:
            k, j = (int(v) for v in outside[0])
            from heeltoe_msgs_py.contract import JOINT_NAMES

            raise ReferenceTrajectoryError(
                f"q[{k}] {JOINT_NAMES[j]} = {self.q[k, j]:.4g} rad is outside its limits "
                f"[{lower[j]}, {upper[j]}] rad ({len(outside)} samples out of limits)"
            )
        self.dq = _check("dq", dq, (n, 12))
        zmp = np.asarray(zmp, dtype=float)
        if zmp.ndim == 2 and zmp.shape[1] == 3:
            zmp = zmp[:, :2]
        self.zmp = _check("zmp", zmp, (n, 2))
        self.trunk_pos = _check("trunk_pos", trunk_pos, (n, 3))
        quat = _check("trunk_quat", trunk_quat, (n, 4))
        norms = np.linalg.norm(quat, axis=1)
        if np.any(norms < 1e-6):
            raise ReferenceTrajectoryError(f"trunk_quat has a zero quaternion at sample {int(np.argmin(norms))}")
        quat = quat / norms[:, None]
        if n > 1:  # hemisphere continuity for interpolation
            flip = np.cumprod(np.where(np.einsum("ij,ij->i", quat[1:], quat[:-1]) < 0.0, -1.0, 1.0))
            quat[1:] *= flip[:, None]
        self.trunk_quat = quat
        self.robot = robot
        if kinematics is None:
            from heeltoe_model.kinematics import RobotKinematics

            kinematics = RobotKinematics(robot)
        self.kinematics = kinematics
        if n > 1:
            from heeltoe_model.finite_difference import first_difference, second_difference

            self.trunk_vel = first_difference(t, self.trunk_pos)
            self.trunk_acc = second_difference(t, self.trunk_pos)
            self._q_spline = CubicHermiteSpline(t, self.q, self.dq, axis=0)
            self._trunk_spline = CubicHermiteSpline(t, self.trunk_pos, self.trunk_vel, axis=0)
        else:
            self.trunk_vel = np.zeros((1, 3))
            self.trunk_acc = np.zeros((1, 3))
        self._grid_cache: dict[float, ReferenceGrid] = {}

    # ---- construction helpers -----------------------------------------------------------------
    @classmethod
    def from_topics(
        cls,
        robot: RobotParams,
        joint_t: np.ndarray,
        q: np.ndarray,
        dq: np.ndarray | None,
        zmp_t: np.ndarray,
        zmp: np.ndarray,
        com_t: np.ndarray,
        trunk_pos: np.ndarray,
        trunk_quat: np.ndarray,
        kinematics: object | None = None,
    ) -> ReferenceTrajectory:
        """Build from the three topics' arrays; the Paths are resampled (linearly) onto the
        joint trajectory's times if their stamps differ, missing velocities are finite
        differences of the positions."""
        joint_t = np.asarray(joint_t, dtype=float)
        q = np.asarray(q, dtype=float)
        if dq is None:
            dq = np.gradient(q, joint_t, axis=0) if joint_t.size > 1 else np.zeros_like(q)

        def resample(ts: np.ndarray, vals: np.ndarray, name: str) -> np.ndarray:
            ts = np.asarray(ts, dtype=float)
            vals = np.asarray(vals, dtype=float)
            if ts.shape == joint_t.shape and np.allclose(ts, joint_t, atol=1e-9):
                return vals
            if ts.size < 1 or vals.shape[0] != ts.size:
                raise ReferenceTrajectoryError(f"{name} has {vals.shape[0]} samples for {ts.size} stamps")
            if ts.size == 1:
                return np.repeat(vals, joint_t.size, axis=0)
            if ts[0] > joint_t[0] + 1e-6 or ts[-1] < joint_t[-1] - 1e-6:
                raise ReferenceTrajectoryError(
                    f"{name} covers [{ts[0]:.3f}, {ts[-1]:.3f}] s"
                    f" but the joint trajectory [{joint_t[0]:.3f}, {joint_t[-1]:.3f}] s"
                )
            return np.stack([np.interp(joint_t, ts, vals[:, i]) for i in range(vals.shape[1])], axis=1)

        return cls(
            robot,
            joint_t,
            q,
            dq,
            resample(zmp_t, np.asarray(zmp, dtype=float)[:, :2], "zmp_reference"),
            resample(com_t, trunk_pos, "com_reference positions"),
            resample(com_t, trunk_quat, "com_reference orientations"),
            kinematics,
        )

    @classmethod
    def from_plan(cls, plan: object, robot: RobotParams, kinematics: object | None = None) -> ReferenceTrajectory:
        """From a planner result exposing ``t, q, dq, zmp, trunk_pos, trunk_quat`` (by those
        names, or ``zmp_ref``/``com``/``trunk_orientation`` alternatives)."""

        def get(*names: str) -> np.ndarray:
            for nm in names:
                if hasattr(plan, nm):
                    return np.asarray(getattr(plan, nm))
            raise ReferenceTrajectoryError(f"plan object has none of the attributes {names}")

        t = get("t")
        pos = get("trunk_pos", "trunk_position", "com")
        try:
            quat = get("trunk_quat", "trunk_orientation")
        except ReferenceTrajectoryError:
            quat = np.tile([0.0, 0.0, 0.0, 1.0], (t.size, 1))
        return cls(robot, t, get("q"), get("dq"), get("zmp", "zmp_ref", "zmp_reference"), pos, quat, kinematics)

    # ---- properties -------------------------------------------------------------------------
    @property
    def t_start(self) -> float:
        return float(self.t[0])

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start

    @property
    def trunk_height(self) -> float:
        """Nominal trunk height h [m]: the mean base_link height over the plan."""
        return float(np.mean(self.trunk_pos[:, 2]))

    # ---- evaluation --------------------------------------------------------------------------
    def _eval(self, times: np.ndarray) -> dict[str, np.ndarray]:
        times = np.asarray(times, dtype=float)
        n = self.t.size
        inside = (times >= self.t[0]) & (times <= self.t[-1])
        tc = np.clip(times, self.t[0], self.t[-1])
        m = inside[:, None].astype(float)
        if n > 1:
            q = self._q_spline(tc)
            dq = self._q_spline(tc, 1) * m
            pos = self._trunk_spline(tc)
            vel = np.stack([np.interp(tc, self.t, self.trunk_vel[:, i]) for i in range(3)], axis=1) * m
            acc = np.stack([np.interp(tc, self.t, self.trunk_acc[:, i]) for i in range(3)], axis=1) * m
            zmp = np.stack([np.interp(tc, self.t, self.zmp[:, i]) for i in range(2)], axis=1)
            j = np.clip(np.searchsorted(self.t, tc, side="right") - 1, 0, n - 2)
            s = ((tc - self.t[j]) / (self.t[j + 1] - self.t[j]))[:, None]
            quat = (1.0 - s) * self.trunk_quat[j] + s * self.trunk_quat[j + 1]
            quat /= np.linalg.norm(quat, axis=1, keepdims=True)
        else:
            k = times.size
            q = np.repeat(self.q, k, axis=0)
            dq = np.zeros((k, 12))
            pos = np.repeat(self.trunk_pos, k, axis=0)
            vel = np.zeros((k, 3))
            acc = np.zeros((k, 3))
            zmp = np.repeat(self.zmp, k, axis=0)
            quat = np.repeat(self.trunk_quat, k, axis=0)
        R_t = rotation_matrices_from_quats(quat)
        sole_R_b = np.empty((times.size, 2, 3, 3))
        sole_p_b = np.empty((times.size, 2, 3))
        for i, side in enumerate(SIDES):
            Rb, pb = self.kinematics.leg_fk_many(side, q[:, 6 * i : 6 * i + 6])  # type: ignore[attr-defined]
            sole_R_b[:, i] = Rb
            sole_p_b[:, i] = pb
        sole_R = np.einsum("kij,knjl->knil", R_t, sole_R_b)
        sole_p = np.einsum("kij,knj->kni", R_t, sole_p_b) + pos[:, None, :]
        contact = self._contact(sole_R, sole_p)
        support = self._support(contact, sole_p, zmp)
        return {
            "t": times,
            "q": q,
            "dq": dq,
            "zmp": zmp,
            "trunk_pos": pos,
            "trunk_vel": vel,
            "trunk_acc": acc,
            "trunk_quat": quat,
            "trunk_R": R_t,
            "sole_R": sole_R,
            "sole_p": sole_p,
            "sole_R_in_base": sole_R_b,
            "sole_p_in_base": sole_p_b,
            "contact": contact,
            "support": support,
        }

    def _contact(self, sole_R: np.ndarray, sole_p: np.ndarray) -> np.ndarray:
        r = self.robot
        z_heel = sole_p[..., 2] + r.heel_offset * sole_R[..., 2, 0]
        z_toe = sole_p[..., 2] + r.toe_offset * sole_R[..., 2, 0]
        return np.minimum(z_heel, z_toe) < CONTACT_TOLERANCE

    @staticmethod
    def _support(contact: np.ndarray, sole_p: np.ndarray, zmp: np.ndarray) -> np.ndarray:
        dist = np.linalg.norm(sole_p[..., :2] - zmp[:, None, :], axis=-1)
        dist = np.where(contact, dist, dist + 1e3)  # prefer feet in contact
        return np.argmin(dist, axis=1).astype(int)

    def at(self, t: float) -> ReferenceSample:
        """The reference at plan time ``t`` [s] (held outside the plan)."""
        if not math.isfinite(t):
            raise ReferenceTrajectoryError(f"t = {t} must be finite")
        e = self._eval(np.array([t]))
        return ReferenceSample(
            t=float(t),
            q=e["q"][0],
            dq=e["dq"][0],
            zmp=e["zmp"][0],
            trunk_pos=e["trunk_pos"][0],
            trunk_vel=e["trunk_vel"][0],
            trunk_acc=e["trunk_acc"][0],
            trunk_quat=e["trunk_quat"][0],
            sole_R=e["sole_R"][0],
            sole_p=e["sole_p"][0],
            contact=e["contact"][0],
            support=int(e["support"][0]),
        )

    def foot_mass_positions(self, sole_R: np.ndarray, sole_p: np.ndarray) -> np.ndarray:
        """Foot masses (ankle points, the thesis' centre of foot) from sole poses [m]."""
        return sole_p + self.robot.ankle_height * sole_R[..., :, 2]

    def grid(self, dt: float, pad_steps: int = 0) -> ReferenceGrid:
        """The reference on t_k = t_0 + k Δt for the plan plus ``pad_steps`` ticks (cached)."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise ReferenceTrajectoryError(f"dt = {dt} s must be a finite number > 0")
        n_plan = int(math.floor(self.duration / dt + 1e-9)) + 1
        key = (round(dt, 12), int(pad_steps))
        cached = self._grid_cache.get(key)  # type: ignore[call-overload]
        if cached is not None:
            return cached
        k_total = n_plan + int(pad_steps)
        times = self.t[0] + dt * np.arange(k_total)
        e = self._eval(times)
        foot_p = self.foot_mass_positions(e["sole_R"], e["sole_p"])
        foot_acc = np.zeros_like(foot_p)
        if k_total >= 3:
            foot_acc[1:-1] = (foot_p[2:] - 2.0 * foot_p[1:-1] + foot_p[:-2]) / (dt * dt)
        foot_acc[n_plan - 1 :] = 0.0  # held after the end
        r = self.robot
        trunk_mass_p = e["trunk_pos"] + np.einsum("kij,j->ki", e["trunk_R"], np.asarray(r.trunk_com_offset))
        zmp_model = three_mass_zmp(r.trunk_mass, r.leg_mass, trunk_mass_p, e["trunk_acc"], foot_p, foot_acc)
        # e holds the sampled fields under their ReferenceGrid names (t, q, dq, zmp, trunk_*, sole_*, contact, support)
        g = ReferenceGrid(dt=float(dt), foot_p=foot_p, foot_acc=foot_acc, zmp_model=zmp_model, n_plan=n_plan, **e)
        self._grid_cache[key] = g  # type: ignore[index]
        return g

    def foot_positions_relative_to_base(self, grid: ReferenceGrid) -> tuple[np.ndarray, np.ndarray]:
        """(p_sup^base (K, 3), p_sw^base (K, 3)) [m]: foot masses minus the trunk position, odom
        axes (eq. 5.2), support/swing per :attr:`ReferenceGrid.support`."""
        rel = grid.foot_p - grid.trunk_pos[:, None, :]
        k = np.arange(grid.size)
        return rel[k, grid.support], rel[k, 1 - grid.support]
