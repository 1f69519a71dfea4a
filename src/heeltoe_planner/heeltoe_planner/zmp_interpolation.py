r"""Reference ZMP trajectory (thesis section 3.3, eq. 3.14-3.22, appendix A).

Coordinates: ``odom``, REP-103 (the thesis' y is negated).  Plan time t [s] as in
:mod:`heeltoe_planner.gait`; inside a segment τ = t - t0.  Notation below: σ = +1 for the
left foot, -1 for the right one; y_c = the mid line between the feet (0 when walking
straight from the origin); d = w/2 - u/2 the distance of a foot's inner edge from y_c;
d' = d + m the via-point distance, m the lateral inset (``lateral_inset``, ≥ ``margin``).

The trajectory is a :class:`~heeltoe_planner.zmp_trajectory.ZmpTrajectory` (one unified formula
per segment, :mod:`heeltoe_planner.zmp_trajectory`); its lateral design (the y pieces of eq.
3.18-3.20, the appendix-A correction of eq. 3.21 and the lateral inset m) is
:mod:`heeltoe_planner.zmp_lateral`'s.  This module reads the via points off the gait and builds
the segments of each phase.

API::

    interpolate_zmp(gait, robot=None, *, margin=ZMP_MARGIN, lateral_omega=None, correct=True,
                    validate=True) -> ZmpTrajectory

Via points (eq. 3.14), read off the gait
-----------------------------------------
For a step whose single support foot S is followed by the landing foot F (3.14's left column:
S = right, right column: S = left)::

    x0 = heel of S           x1 = toe of S            (x0 -> x1 during SS, heel-toe roll)
    x3 = heel of F           x2 = (x1 + x3) / 2       (x1 -> x3 during DS; x2 = its offset)
    y0 = y1 = σ_S d' + y_c   y3 = σ_F d' + y_c        (inner edges, inset by m)

3.14 has x3 = x_left(2 i t_s) + l_step / 2 in its right column; it must be x_left(2 i t_s)
+ l_step = x_right((2i+1) t_s), the heel of the landing foot like in the left column: with
l_step / 2 the DS would end in the gap between the feet, and the next SS would start outside
its own foot (eq. 3.9).

x: cosine-cosine (eq. 3.15-3.17)
--------------------------------
A segment x(τ) = O + A cos(ω τ + φ) from x_a to x_b with offset O = (x_a + x_b)/2 and initial
slope ẋ_a satisfies x(0) = x_a, ẋ(0) = ẋ_a iff A cos φ = x_a - O, A sin φ = -ẋ_a / ω, hence
φ = atan2(-ẋ_a / ω, x_a - O) (the thesis' garbled "φ2 = atan2(-ẋ0 / (ω1 x_zmp))") and
x(T) = x_b iff

    (x_a - x_b)/2 cos(ω T) + (ẋ_a / ω) sin(ω T) = (x_b - x_a)/2 .               (3.16/3.17)

3.16 is this for x0 -> x1 and 3.17 for x1 -> x3.  The thesis labels index 1 "double support"
and writes t_ds in 3.16 and t_ss in 3.17, but x0 -> x1 is the roll from the heel to the toe of
the support foot (inside 3.4 / 3.9 only during SS) and x1 -> x3 crosses from the rear toe to
the front heel (inside 3.6 / 3.11 only during DS).  So T = t_ss in 3.16 and T = t_ds in 3.17
(consistent with the thesis' own "this equation should yield ω1 < 2π/t_ss" and "O2 = x2").
The thesis sets the offsets to the midpoints "so the first derivative is zero at the
transitions": with ẋ_a = 0 the equation is cos(ω T) = -1, whose root below 2π/T is ω = π/T,
φ = 0, and the end slope is zero again.  Every x segment here is such a half cosine.

Start phase (designed here; the thesis gives no formula)
--------------------------------------------------------
x: half cosine (ω = π / t_start) from the mid point of the feet to the heel of the left foot
(x0 of SS_1).  y: the ZMP rests on y_c, then moves onto the left foot along a cosine from its
minimum, y = y_c + σ_L A (1 - cos ω (τ - τ_d)) for τ ≥ τ_d, arriving at y0 with the slope s of
the lateral chain: value and slope at both ends continuous.  A (1 - cos θ) = d',
A ω sin θ = s give θ = ω T' = 2 atan(d' ω / s).  With the sway frequency ω = π / t_s,
T' = θ / ω and τ_d = t_start - T' (table 7.1: 0.28 s of transfer after 0.42 s of rest; a cosine
from rest over the whole 0.7 s could only reach 2 d' / t_start = 0.13 m/s of the 0.30 m/s
needed); if T' > t_start, τ_d = 0 and ω solves d' ω cot(ω t_start / 2) = s (a root in
(π / t_s, π / t_start) exists then).  The second derivative jumps at τ_d (C¹ like every joint).

Closing step and end phase (eq. 3.22, A.2)
------------------------------------------
Step N puts the left foot next to the right one, so SS_N's x goes from the right heel to the
sole point x_N of the right foot (not to the toe: the body does not move on), and x stays at
x_N through DS_N and the end phase.  y = A + B e^{-α τ} (3.22) needs the ZMP to be moving
towards A when it starts; the last quadratic ends on the right inner edge moving inwards with
slope s, so the exponential starts with DS_N: A = y_c, B = y0 - y_c, α = -ẏ / B = s / d' > 0
(value and slope continuous; ẏ -> 0 as A.2 requires).  The last sample is then y_c up to
``end_residual`` = |B| e^{-α (t_ds + t_end)}.

Validation: the trajectory is sampled at ``gait.sample_times()`` and every sample must be in its
"thesis" support polygon (signed distance ≥ -1e-9 m; it is 0 where the thesis puts the ZMP on
a heel or toe edge at a phase boundary); otherwise :class:`InfeasibleGaitError` names the phase.
Nothing is ever clipped.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from heeltoe_model.footstep import LEFT, RIGHT
from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import InfeasibleGaitError, PlanningError
from heeltoe_planner.gait import Gait, Phase
from heeltoe_planner.zmp_lateral import LateralDesign, correction_k, lateral_design
from heeltoe_planner.zmp_trajectory import ZmpSegment, ZmpTrajectory, axis_tables, segment_coeffs

ZMP_MARGIN = 0.005  # lateral inset of the via points / clearance the correction restores [m]
CONTAINMENT_TOL = 1e-9  # allowed negative signed distance of a sample (rounding) [m]


def _half_cosine(x_a: float, x_b: float, T: float) -> tuple[dict[str, float], dict[str, float]]:
    """x(τ) = O + A cos(π τ / T), O = (x_a + x_b)/2, A = (x_a - x_b)/2: eq. 3.16/3.17 with ẋ_a = 0."""
    O, A, omega = 0.5 * (x_a + x_b), 0.5 * (x_a - x_b), math.pi / T
    return {"O": O, "A": A, "omega": omega, "phi": 0.0}, segment_coeffs(c0=O, A=A, omega=omega)


def cosine_equation_residual(x_a: float, v_a: float, x_b: float, offset: float, omega: float, T: float) -> float:
    """Residual of eq. 3.16 / 3.17 / 3.19 (as corrected above) [m]:
    (x_a - O) cos(ω T) + (v_a / ω) sin(ω T) - (x_b - O)."""
    return (x_a - offset) * math.cos(omega * T) + (v_a / omega) * math.sin(omega * T) - (x_b - offset)


def interpolate_zmp(
    gait: Gait,
    robot: RobotParams | None = None,
    *,
    margin: float = ZMP_MARGIN,
    lateral_omega: float | None = None,
    correct: bool = True,
    validate: bool = True,
) -> ZmpTrajectory:
    """The reference ZMP of ``gait`` (eq. 3.14-3.22, appendix A); see the module docstring.

    robot: defaults to ``gait.robot`` (must be the same geometry).  margin [m]: lateral inset
    of the via points (at least) and the clearance the correction restores.  lateral_omega ω3
    [rad/s]: None = the default design (parabola vertex on the foot centre line, ω3 ≥ π / t_s);
    an explicit value is used as given (π / t_s reproduces the thesis' corrections).  correct=False skips the
    appendix-A correction (for figure 7.3a;
    such a trajectory may leave the polygon, so it is not validated).  validate: check every
    plan sample against the "thesis" support polygons.
    Raises :class:`InfeasibleGaitError` naming the quantity and its limit.
    """
    robot = gait.robot if robot is None else robot
    _check_inputs(gait, robot, lateral_omega, margin)
    lat = lateral_design(gait, robot, margin, lateral_omega)
    xs: list[ZmpSegment] = []
    ys: list[ZmpSegment] = []
    for ph in gait.phases:
        if ph.kind == "start":
            x_seg, y_seg = _start_segments(ph, robot, lat)
        elif ph.kind == "ss":
            x_seg, y_seg = _ss_segments(ph, robot, lat, correct, gait.params.double_support_ratio)
        elif ph.kind == "ds" and not ph.last_step:
            x_seg, y_seg = _ds_segments(ph, robot, lat)
        else:  # DS_N and the end phase
            x_seg, y_seg = _end_segments(ph, gait, lat)
        xs.append(x_seg)
        ys.append(y_seg)

    segments = xs + ys
    corrected = [i for i, sgm in enumerate(segments) if sgm.corrected]
    tables = axis_tables(xs, ys)
    s, d_via = lat.s, lat.d_via
    end_residual = abs(d_via) * math.exp(-(s / d_via) * (gait.params.t_ds + gait.params.end_time))
    traj = ZmpTrajectory(
        gait=gait, segments=segments, corrected_segments=corrected, margin=margin, lateral_inset=lat.m,
        lateral_slope=s, lateral_omega=lat.omega3, end_residual=end_residual, _tables=tables,
    )
    if validate and correct:
        _validate(traj)
    return traj


def _check_inputs(gait: Gait, robot: RobotParams, lateral_omega: float | None, margin: float) -> None:
    """:func:`interpolate_zmp`'s input checks (raises naming the value and its limit)."""
    if robot.foot_length != gait.robot.foot_length or robot.foot_width != gait.robot.foot_width:
        raise PlanningError("robot geometry differs from the one the gait was planned with")
    p = gait.params
    for side in (LEFT, RIGHT):
        for f in gait.footsteps[side]:
            if f.yaw != 0.0:
                raise PlanningError(f"footstep {f} has yaw {f.yaw}: only straight walking is interpolated (eq. 3.3)")
    u = robot.foot_width
    t_ds = p.t_ds
    if lateral_omega is not None and not (0.0 < lateral_omega < math.pi / t_ds):
        raise InfeasibleGaitError(
            f"lateral_omega = {lateral_omega} rad/s must lie in (0, π / t_ds = {math.pi / t_ds:.4f}) rad/s (eq. 3.19)"
        )
    if not (0.0 <= margin < 0.25 * u):
        raise PlanningError(f"margin = {margin} m must lie in [0, u/4 = {0.25 * u}) m")


def _start_segments(ph: Phase, robot: RobotParams, lat: LateralDesign) -> tuple[ZmpSegment, ZmpSegment]:
    """The start phase (designed here, module docstring; the thesis gives no formula): x a half
    cosine from the feet's midpoint to the left heel; y at rest, then a cosine onto the first via
    point arriving with the junction slope s."""
    T = ph.duration
    x_a = 0.5 * (ph.feet[LEFT].x + ph.feet[RIGHT].x)
    x_b = ph.feet[LEFT].heel_x(robot)
    prm, cf = _half_cosine(x_a, x_b, T)
    x_seg = ZmpSegment(ph.t0, ph.t1, ph.kind, "x", "cosine", ph.index, prm, None, cf)
    d_via, s, omega_thesis = lat.d_via, lat.s, lat.omega_thesis
    theta = 2.0 * math.atan(d_via * omega_thesis / s)
    t_move = theta / omega_thesis
    if t_move <= T:
        om, tau_d = omega_thesis, T - t_move
    else:
        lo, hi = omega_thesis, math.pi / T
        residual = lambda o: d_via * o / math.tan(0.5 * o * T) - s  # noqa: E731 - used at once by brentq
        om, tau_d = brentq(residual, lo, hi * (1.0 - 1e-12), xtol=1e-14, rtol=1e-14), 0.0
        theta = om * T
    amp = d_via / (1.0 - math.cos(theta))
    sg = lat.sigma[LEFT]
    y_c = lat.y_c
    prm = {"O": y_c, "A": amp, "omega": om, "tau_d": tau_d, "side": sg}
    cf = segment_coeffs(c0=y_c + sg * amp, A=-sg * amp, omega=om, tau_d=tau_d)
    return x_seg, ZmpSegment(ph.t0, ph.t1, ph.kind, "y", "rest_cosine", ph.index, prm, None, cf)


def _ss_segments(
    ph: Phase, robot: RobotParams, lat: LateralDesign, correct: bool, double_support_ratio: float
) -> tuple[ZmpSegment, ZmpSegment]:
    """A single support: x a half cosine heel -> toe (eq. 3.15-3.16; the sole point x_N on the
    last step); y the quadratic of eq. 3.18 through the via point, with the correction of eq.
    3.21 / appendix A where it leaves the foot (``correct``)."""
    T = ph.duration
    foot = ph.support_foot
    assert foot is not None
    x_b = foot.x if ph.last_step else foot.toe_x(robot)
    prm, cf = _half_cosine(foot.heel_x(robot), x_b, T)
    x_seg = ZmpSegment(ph.t0, ph.t1, ph.kind, "x", "cosine", ph.index, prm, None, cf)
    s, m = lat.s, lat.m
    sg = lat.sigma[ph.support]
    b0, b1, b2 = lat.via(ph.support), sg * s, -sg * s / T
    prm = {"b0": b0, "b1": b1, "b2": b2}
    corr = None
    if lat.p0 > lat.p_allow and correct:
        k = correction_k(s, T, lat.p0, lat.p_star)
        if s / T * T * T / 4.0 - k * (T * T / 4.0) ** 2 < -m:
            raise InfeasibleGaitError(
                f"the single-support quadratic overshoots the foot by {lat.p0 - lat.p_allow:.4f} m; the appendix-A "
                f"correction would pull it across the inner edge (double_support_ratio = "
                f"{double_support_ratio} too small for lateral_omega = {lat.omega3:.3f} rad/s)"
            )
        corr = -sg * k
        prm["delta_c"] = corr
    cf = segment_coeffs(c0=b0, c1=b1, c2=b2, cq=corr or 0.0, T=T)
    return x_seg, ZmpSegment(ph.t0, ph.t1, ph.kind, "y", "quadratic", ph.index, prm, corr, cf)


def _ds_segments(ph: Phase, robot: RobotParams, lat: LateralDesign) -> tuple[ZmpSegment, ZmpSegment]:
    """A double support DS_i, i < N: x a half cosine rear toe -> front heel (eq. 3.15, 3.17); y the
    cosine of ω3 and φ3 between the two via points (eq. 3.19-3.20)."""
    T = ph.duration
    assert ph.rear is not None and ph.front is not None
    prm, cf = _half_cosine(ph.rear.toe_x(robot), ph.front.heel_x(robot), T)
    x_seg = ZmpSegment(ph.t0, ph.t1, ph.kind, "x", "cosine", ph.index, prm, None, cf)
    sg = lat.sigma[ph.rear.side]
    B = sg * lat.d_via / math.cos(lat.phi3)
    y_c, omega3, phi3 = lat.y_c, lat.omega3, lat.phi3
    prm = {"O3": y_c, "B": B, "omega3": omega3, "phi3": phi3}
    cf = segment_coeffs(c0=y_c, A=B, omega=omega3, phi=phi3)
    return x_seg, ZmpSegment(ph.t0, ph.t1, ph.kind, "y", "cosine", ph.index, prm, None, cf)


def _end_segments(ph: Phase, gait: Gait, lat: LateralDesign) -> tuple[ZmpSegment, ZmpSegment]:
    """DS_N and the end phase: x constant at the feet's midpoint; y the exponential of eq. 3.22
    (A.2) from the last via point to the mid line."""
    x_fin = 0.5 * (ph.feet[LEFT].x + ph.feet[RIGHT].x)
    x_seg = ZmpSegment(ph.t0, ph.t1, ph.kind, "x", "constant", ph.index, {"x": x_fin}, None, segment_coeffs(c0=x_fin))
    last_ds = gait.phases[-2]
    y_c, d_via = lat.y_c, lat.d_via
    B = lat.sigma[RIGHT] * d_via  # SS_N: the right foot supports (N even)
    alpha = lat.s / d_via
    tau_o = ph.t0 - last_ds.t0
    prm = {"A": y_c, "B": B, "alpha": alpha, "t_ref": last_ds.t0}
    cf = segment_coeffs(c0=y_c, B=B, alpha=alpha, tau_o=tau_o)
    return x_seg, ZmpSegment(ph.t0, ph.t1, ph.kind, "y", "exponential", ph.index, prm, None, cf)


def _validate(traj: ZmpTrajectory) -> None:
    """Every plan sample inside its "thesis" support polygon, else InfeasibleGaitError."""
    from heeltoe_planner.support_polygon import signed_distances

    gait = traj.gait
    t = gait.sample_times()
    sd = signed_distances(gait, t, traj.evaluate(t), mode="thesis")
    i = int(np.argmin(sd))
    if sd[i] < -CONTAINMENT_TOL:
        ph: Phase = gait.phase_at(float(t[i]))
        raise InfeasibleGaitError(
            f"reference ZMP leaves the support polygon by {-sd[i]:.4g} m at t = {t[i]:.4f} s "
            f"({ph.kind} phase {ph.index}, step {ph.step_index}) for {gait.params}"
        )
