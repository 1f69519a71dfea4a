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
  (:func:`heeltoe_planner.three_mass.first_difference` / ``second_difference``, the operators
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
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from heeltoe_controller.preview_control import three_mass_zmp
from heeltoe_msgs_py.contract import SIDES
from heeltoe_msgs_py.robot import RobotParams

CONTACT_TOLERANCE = 2e-3  # [m] a sole edge this close to z = 0 touches the ground
SYNTHETIC_STEP_LENGTH = 0.35  # [m] default step of :func:`synthetic_walk` (flat feet)
GENERATOR_JERK_WEIGHT = 1e-9  # R of the synthetic pattern generator (tight ZMP tracking)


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


@dataclass(frozen=True)
class ReferenceGrid:
    """The reference sampled at t_k = k Δt, k = 0 .. K-1 (plan time; past the end: the last
    sample).  Per-foot arrays have axis 1 = (left, right) in :data:`SIDES` order."""

    dt: float  # Δt [s]
    t: np.ndarray  # (K,) [s]
    q: np.ndarray  # (K, 12) [rad]
    dq: np.ndarray  # (K, 12) [rad/s]
    zmp: np.ndarray  # (K, 2) reference ZMP in odom [m]
    trunk_pos: np.ndarray  # (K, 3) [m]
    trunk_vel: np.ndarray  # (K, 3) [m/s]
    trunk_acc: np.ndarray  # (K, 3) [m/s²]
    trunk_quat: np.ndarray  # (K, 4) xyzw
    trunk_R: np.ndarray  # (K, 3, 3)
    sole_R: np.ndarray  # (K, 2, 3, 3) sole orientation in odom
    sole_p: np.ndarray  # (K, 2, 3) sole position in odom [m]
    sole_R_in_base: np.ndarray  # (K, 2, 3, 3) = leg_fk(q) rotation (IK target)
    sole_p_in_base: np.ndarray  # (K, 2, 3) = leg_fk(q) position [m] (IK target)
    foot_p: np.ndarray  # (K, 2, 3) foot masses (ankle points) in odom [m]
    foot_acc: np.ndarray  # (K, 2, 3) [m/s²]
    zmp_model: np.ndarray  # (K, 2) three-mass ZMP (eq. 2.3-2.4) of the reference motion [m]
    contact: np.ndarray  # (K, 2) bool
    support: np.ndarray  # (K,) int: index into SIDES of the support foot
    n_plan: int  # ticks 0 .. n_plan-1 lie within the plan [t_0, t_end]

    @property
    def size(self) -> int:
        return int(self.t.size)


@dataclass(frozen=True)
class ReferenceSample:
    """The reference at one time (see :meth:`ReferenceTrajectory.at`)."""

    t: float
    q: np.ndarray
    dq: np.ndarray
    zmp: np.ndarray
    trunk_pos: np.ndarray
    trunk_vel: np.ndarray
    trunk_acc: np.ndarray
    trunk_quat: np.ndarray
    sole_R: np.ndarray  # (2, 3, 3)
    sole_p: np.ndarray  # (2, 3)
    contact: np.ndarray  # (2,) bool
    support: int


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
            :class:`heeltoe_planner.kinematics.RobotKinematics`).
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
            from heeltoe_planner.kinematics import RobotKinematics

            kinematics = RobotKinematics(robot)
        self.kinematics = kinematics
        if n > 1:
            from heeltoe_planner.three_mass import first_difference, second_difference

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
        g = ReferenceGrid(
            dt=float(dt),
            t=times,
            q=e["q"],
            dq=e["dq"],
            zmp=e["zmp"],
            trunk_pos=e["trunk_pos"],
            trunk_vel=e["trunk_vel"],
            trunk_acc=e["trunk_acc"],
            trunk_quat=e["trunk_quat"],
            trunk_R=e["trunk_R"],
            sole_R=e["sole_R"],
            sole_p=e["sole_p"],
            sole_R_in_base=e["sole_R_in_base"],
            sole_p_in_base=e["sole_p_in_base"],
            foot_p=foot_p,
            foot_acc=foot_acc,
            zmp_model=zmp_model,
            contact=e["contact"],
            support=e["support"],
            n_plan=n_plan,
        )
        self._grid_cache[key] = g  # type: ignore[index]
        return g

    def foot_positions_relative_to_base(self, grid: ReferenceGrid) -> tuple[np.ndarray, np.ndarray]:
        """(p_sup^base (K, 3), p_sw^base (K, 3)) [m]: foot masses minus the trunk position, odom
        axes (eq. 5.2), support/swing per :attr:`ReferenceGrid.support`."""
        rel = grid.foot_p - grid.trunk_pos[:, None, :]
        k = np.arange(grid.size)
        return rel[k, grid.support], rel[k, 1 - grid.support]


# ---------------------------------------------------------------------------------------------
# a synthetic walk (tests and benchmarks without the planner)
# ---------------------------------------------------------------------------------------------
def _min_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def synthetic_walk(
    robot: RobotParams,
    params: object | None = None,
    *,
    lift: float = 0.04,
    settle_time: float = 1.0,
    pre_roll: float = 1.0,
    kinematics: object | None = None,
) -> ReferenceTrajectory:
    """A flat-foot walk with the table 7.1 timing, consistent with the three-mass model.

    ``params``: a :class:`heeltoe_planner.params.WalkParams` (default: table 7.1 with
    ``step_length = 0.35`` m -- the thesis' 0.6 m step at h = 0.55 m needs the heel-toe roll
    to stay within leg reach; flat-footed the trailing leg would be out of reach).  Feet start
    side by side at y = ±step_width/2; the right foot moves first, every step puts the swing
    foot ``step_length`` ahead of the support foot except the last, which closes alongside.
    Swing: minimum-jerk in x, ``lift · sin⁴(π s)`` in z (zero acceleration at lift-off and
    touch-down).  ZMP reference: centre -> left foot during the start phase, on the support
    foot in single support, minimum-jerk transfer in double support, back to the centre at the
    end, held for ``settle_time`` [s] more so the trunk comes to rest; the walk is preceded by
    ``pre_roll`` [s] of standing with the ZMP at the centre, so that the preview generator can
    anticipate the first ZMP shift (without it the trunk's start transient leaves a ~6 cm
    model/reference mismatch).  Trunk: Kajita's preview
    pattern generator on the three-mass output model with the feet fixed in odom (eq. 5.16 from
    rest, 2 s preview), at height h, upright.  Joints: analytic IK, dq by central differences.
    This is NOT the thesis planner (ch. 3-4); it only gives the controller a realistic plan.
    """
    from heeltoe_controller.preview_control import PreviewLaw, gain_synthesis, offset_e, output_row
    from heeltoe_planner.inverse_kinematics import make_ik
    from heeltoe_planner.params import WalkParams

    p = params if params is not None else WalkParams(step_length=SYNTHETIC_STEP_LENGTH)
    dt = float(p.sample_time)  # type: ignore[attr-defined]
    n_steps, L, ts = int(p.n_steps), float(p.step_length), float(p.step_time)  # type: ignore[attr-defined]
    t_ds, t_ss = float(p.t_ds), float(p.t_ss)  # type: ignore[attr-defined]
    t_start, t_end = float(p.start_time), float(p.end_time) + settle_time  # type: ignore[attr-defined]
    h, w = float(p.trunk_height), float(p.step_width)  # type: ignore[attr-defined]
    T = pre_roll + t_start + n_steps * ts + t_end
    t = np.arange(int(round(T / dt)) + 1) * dt
    n = t.size
    feet = np.zeros((n, 2, 3))  # sole positions, left/right
    feet[:, 0, 1], feet[:, 1, 1] = 0.5 * w, -0.5 * w
    zmp = np.zeros((n, 2))
    # footstep x positions and phase bookkeeping
    x_foot = [0.0, 0.0]
    seg_t = [0.0, pre_roll, pre_roll + t_start]
    seg_zmp = [np.zeros(2), np.zeros(2), np.array([0.0, 0.5 * w])]  # start: centre -> left (support)
    swings = []  # (t0, t1, side, x0, x1)
    t_cur = pre_roll + t_start
    for i in range(n_steps):
        side = 1 if i % 2 == 0 else 0  # right first
        sup = 1 - side
        x0 = x_foot[side]
        x1 = x_foot[sup] + (L if i < n_steps - 1 else 0.0)
        swings.append((t_cur, t_cur + t_ss, side, x0, x1))
        x_foot[side] = x1
        t_cur += t_ss
        seg_t.append(t_cur)
        seg_zmp.append(np.array([x_foot[sup], feet[0, sup, 1]]))  # stay on the support foot
        t_cur += t_ds
        nxt = np.array([x1, feet[0, side, 1]]) if i < n_steps - 1 else np.array([0.5 * (x_foot[0] + x_foot[1]), 0.0])
        seg_t.append(t_cur)
        seg_zmp.append(nxt)
    seg_t.append(t_cur + float(p.end_time))  # type: ignore[attr-defined]
    seg_zmp.append(seg_zmp[-1])
    # ZMP: minimum-jerk blend between the keyframes
    for j in range(len(seg_t) - 1):
        a, b = seg_t[j], seg_t[j + 1]
        m = (t >= a) & (t <= b)
        s = _min_jerk((t[m] - a) / max(b - a, 1e-9))[:, None]
        zmp[m] = (1.0 - s) * seg_zmp[j] + s * seg_zmp[j + 1]
    zmp[t > seg_t[-1]] = seg_zmp[-1]
    # feet
    for t0, t1, side, x0, x1 in swings:
        during = (t >= t0) & (t <= t1)
        after = t > t1
        s = (t[during] - t0) / (t1 - t0)
        feet[during, side, 0] = x0 + (x1 - x0) * _min_jerk(s)
        feet[during, side, 2] = lift * np.sin(math.pi * s) ** 4
        feet[after, side, 0] = x1
    # trunk by preview pattern generation on p = D X + E + F[k] (feet fixed in odom); F from
    # the exact three-mass ZMP (eq. 2.3) at the previous trunk iterate (fixed point, 3 passes)
    d = output_row(robot, h)
    E = offset_e(robot)
    masses = feet + np.array([0.0, 0.0, robot.ankle_height])  # foot masses at the ankles
    acc_feet = np.zeros_like(masses)
    acc_feet[1:-1] = (masses[2:] - 2.0 * masses[1:-1] + masses[:-2]) / (dt * dt)
    N = int(round(2.0 / dt))
    gains = gain_synthesis(dt, N, d, 1.0, GENERATOR_JERK_WEIGHT)
    trunk = np.zeros((n, 2))
    trunk_acc = np.zeros((n, 2))
    for _ in range(3):
        X3 = np.column_stack([trunk, np.full(n, h)])
        A3 = np.column_stack([trunk_acc, np.zeros(n)])
        p3 = three_mass_zmp(robot.trunk_mass, robot.leg_mass, X3, A3, masses, acc_feet)
        F = p3 - (d[0] * trunk + d[2] * trunk_acc) - E
        r = zmp - E - F
        law = PreviewLaw(gains)
        dr = np.diff(np.concatenate([r, np.repeat(r[-1:], N + 1, axis=0)]), axis=0, prepend=r[:1])
        for k in range(n):
            trunk[k] = law.X[0]
            trunk_acc[k] = law.X[2]
            law.step(d @ law.X - r[k], dr[k + 1 : k + 1 + N])
    trunk_pos = np.column_stack([trunk, np.full(n, h)])
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    ik = make_ik("analytic", robot)
    q = np.zeros((n, 12))
    R_flat = np.repeat(np.eye(3)[None], n, axis=0)
    for i, side_name in enumerate(SIDES):
        p_rel = feet[:, i, :] - trunk_pos
        q[:, 6 * i : 6 * i + 6] = ik.solve_many(side_name, R_flat, p_rel)
    dq: np.ndarray = np.gradient(q, t, axis=0)  # type: ignore[assignment]  # numpy stub: 2-D -> tuple even with axis=
    dq[0] = 0.0
    dq[-1] = 0.0
    return ReferenceTrajectory(robot, t, q, dq, zmp, trunk_pos, quat, kinematics)
