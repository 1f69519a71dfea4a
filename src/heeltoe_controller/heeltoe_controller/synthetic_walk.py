"""A synthetic walk for tests and benchmarks without the planner (thesis ch. 5's pattern generator).

:func:`synthetic_walk` builds a flat-foot walk with the table 7.1 timing whose trunk is the
preview-control answer (eq. 5.16, jerk weight ``GENERATOR_JERK_WEIGHT``) for the three-mass
model (eq. 2.3-2.4), so it is consistent with the controller's model, and joints by the analytic
IK (6.4.2).
"""

from __future__ import annotations

import math

import numpy as np

from heeltoe_controller.preview_control import three_mass_zmp
from heeltoe_controller.reference_trajectory import ReferenceTrajectory
from heeltoe_model.robot import RobotParams
from heeltoe_msgs_py.contract import SIDES

SYNTHETIC_STEP_LENGTH = 0.35  # [m] default step of :func:`synthetic_walk` (flat feet)
GENERATOR_JERK_WEIGHT = 1e-9  # R of the synthetic pattern generator (tight ZMP tracking)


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

    ``params``: a :class:`heeltoe_model.walk_params.WalkParams` (default: table 7.1 with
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
    from heeltoe_model.walk_params import WalkParams

    p = params if params is not None else WalkParams(step_length=SYNTHETIC_STEP_LENGTH)
    dt = float(p.sample_time)  # type: ignore[attr-defined]
    n_steps, ts = int(p.n_steps), float(p.step_time)  # type: ignore[attr-defined]
    t_start, t_end = float(p.start_time), float(p.end_time) + settle_time  # type: ignore[attr-defined]
    h, w = float(p.trunk_height), float(p.step_width)  # type: ignore[attr-defined]
    T = pre_roll + t_start + n_steps * ts + t_end
    t = np.arange(int(round(T / dt)) + 1) * dt
    n = t.size
    feet = np.zeros((n, 2, 3))  # sole positions, left/right
    feet[:, 0, 1], feet[:, 1, 1] = 0.5 * w, -0.5 * w
    seg_t, seg_zmp, swings = _keyframes(p, pre_roll, (feet[0, 0, 1], feet[0, 1, 1]))
    zmp = _zmp_reference(t, seg_t, seg_zmp)
    _swing_feet(feet, t, swings, lift)
    trunk_pos = _preview_trunk(robot, feet, zmp, h, dt)
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    q, dq = _joints(robot, feet, trunk_pos, t)
    return ReferenceTrajectory(robot, t, q, dq, zmp, trunk_pos, quat, kinematics)


def _keyframes(
    p: object, pre_roll: float, foot_y: tuple[float, float]
) -> tuple[list[float], list[np.ndarray], list[tuple[float, float, int, float, float]]]:
    """The ZMP keyframes (times [s], points (2,) [m]) and the swings (t0, t1, side, x0, x1) of
    :func:`synthetic_walk`'s walk; ``foot_y`` the feet's lateral positions (left, right) [m]."""
    n_steps, L = int(p.n_steps), float(p.step_length)  # type: ignore[attr-defined]
    t_ds, t_ss = float(p.t_ds), float(p.t_ss)  # type: ignore[attr-defined]
    t_start = float(p.start_time)  # type: ignore[attr-defined]
    x_foot = [0.0, 0.0]
    seg_t = [0.0, pre_roll, pre_roll + t_start]
    seg_zmp = [np.zeros(2), np.zeros(2), np.array([0.0, foot_y[0]])]  # start: centre -> left (support)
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
        seg_zmp.append(np.array([x_foot[sup], foot_y[sup]]))  # stay on the support foot
        t_cur += t_ds
        nxt = np.array([x1, foot_y[side]]) if i < n_steps - 1 else np.array([0.5 * (x_foot[0] + x_foot[1]), 0.0])
        seg_t.append(t_cur)
        seg_zmp.append(nxt)
    seg_t.append(t_cur + float(p.end_time))  # type: ignore[attr-defined]
    seg_zmp.append(seg_zmp[-1])
    return seg_t, seg_zmp, swings


def _zmp_reference(t: np.ndarray, seg_t: list[float], seg_zmp: list[np.ndarray]) -> np.ndarray:
    """ZMP (N, 2) [m]: a minimum-jerk blend between the keyframes, held after the last."""
    zmp = np.zeros((t.size, 2))
    for j in range(len(seg_t) - 1):
        a, b = seg_t[j], seg_t[j + 1]
        m = (t >= a) & (t <= b)
        s = _min_jerk((t[m] - a) / max(b - a, 1e-9))[:, None]
        zmp[m] = (1.0 - s) * seg_zmp[j] + s * seg_zmp[j + 1]
    zmp[t > seg_t[-1]] = seg_zmp[-1]
    return zmp


def _swing_feet(feet: np.ndarray, t: np.ndarray, swings: list[tuple[float, float, int, float, float]],
                lift: float) -> None:
    """Write the swings into ``feet`` (N, 2, 3): minimum-jerk in x, ``lift · sin⁴(π s)`` in z."""
    for t0, t1, side, x0, x1 in swings:
        during = (t >= t0) & (t <= t1)
        after = t > t1
        s = (t[during] - t0) / (t1 - t0)
        feet[during, side, 0] = x0 + (x1 - x0) * _min_jerk(s)
        feet[during, side, 2] = lift * np.sin(math.pi * s) ** 4
        feet[after, side, 0] = x1


def _preview_trunk(robot: RobotParams, feet: np.ndarray, zmp: np.ndarray, h: float, dt: float) -> np.ndarray:
    """Trunk positions (N, 3) [m] by preview pattern generation on p = D X + E + F[k] (feet fixed
    in odom); F from the exact three-mass ZMP (eq. 2.3) at the previous trunk iterate (fixed
    point, 3 passes)."""
    from heeltoe_controller.preview_control import PreviewLaw, gain_synthesis, offset_e, output_row

    n = zmp.shape[0]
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
    return np.column_stack([trunk, np.full(n, h)])


def _joints(robot: RobotParams, feet: np.ndarray, trunk_pos: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles (N, 12) by the analytic IK (upright trunk, flat feet) and their rates by
    central differences (zero at both ends)."""
    from heeltoe_model.inverse_kinematics import make_ik

    n = t.size
    ik = make_ik("analytic", robot)
    q = np.zeros((n, 12))
    R_flat = np.repeat(np.eye(3)[None], n, axis=0)
    for i, side_name in enumerate(SIDES):
        p_rel = feet[:, i, :] - trunk_pos
        q[:, 6 * i : 6 * i + 6] = ik.solve_many(side_name, R_flat, p_rel)
    dq: np.ndarray = np.gradient(q, t, axis=0)  # type: ignore[assignment]  # numpy stub: 2-D -> tuple even with axis=
    dq[0] = 0.0
    dq[-1] = 0.0
    return q, dq
