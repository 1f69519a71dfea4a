r"""Reference ZMP trajectory (thesis section 3.3, eq. 3.14-3.22, appendix A).

Coordinates: ``odom``, REP-103 (the thesis' y is negated).  Plan time t [s] as in
:mod:`heeltoe_planner.gait`; inside a segment τ = t - t0.  Notation below: σ = +1 for the
left foot, -1 for the right one; y_c = the mid line between the feet (0 when walking
straight from the origin); d = w/2 - u/2 the distance of a foot's inner edge from y_c;
d' = d + m the via-point distance, m the lateral inset (``lateral_inset``, ≥ ``margin``).

API::

    interpolate_zmp(gait, robot=None, *, margin=ZMP_MARGIN, lateral_omega=None, correct=True,
                    validate=True) -> ZmpTrajectory
    ZmpTrajectory.evaluate(t) / derivative(t) / second_derivative(t) -> (N, 2)   [m, m/s, m/s²]
    ZmpTrajectory.evaluate_uncorrected(t) -> (N, 2)     without the appendix-A correction
    ZmpTrajectory.segments (x pieces, then y pieces; ZmpSegment: t0, t1, kind, axis, form,
        phase_index, params, correction, value(t), derivative(t, order)),
        .corrected_segments (indices into segments), .corrected_phases, .lateral_slope,
        .lateral_omega, .lateral_inset, .margin, .end_residual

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

y: quadratic-cosine (eq. 3.18-3.20)
------------------------------------
SS: y2(τ) = b0 + b1 τ + b2 τ² with b0 = y0, b1 = the incoming slope, y2(t_ss) = y1 = y0:
b2 = -b1 / t_ss (a parabola with its vertex at t_ss/2, exit slope -b1).
DS: y1(τ) = O3 + B cos(ω3 τ + φ3) with O3 = y_c (3.19 only holds with the offset on the mid
line: y1 = -y3 about it).  With y(0) = y1, ẏ(0) = ẏ1 (the slope at the START of the DS, the
end of the preceding quadratic; 3.19's ẏ1 multiplies sin/ω, so "the derivative at the end of
y1" in the text is a slip), y(t_ds) = y3:

    (y1 - O3) cos(ω3 t_ds) + (ẏ1 / ω3) sin(ω3 t_ds) = y3 - O3 ,                  (3.19)
    φ3 = atan2(-ẏ1 / ω3, y1 - O3) ,  B = sqrt((y1 - O3)² + (ẏ1/ω3)²) .           (3.20)

3.20's case split on the sign of ẏ1 with a one-argument atan2 of the ratio loses the
quadrant, which depends on the signs of both ẏ1 and y1 - O3; the two-argument form above is
what both cases must mean.  With y3 - O3 = -(y1 - O3) the monotone root is ω3 t_ds = π - 2 φ3'
(φ3' = atan(s / (ω3 d')) the angle for the foot on the + side), and then the exit slope equals
the entry slope: |ẏ| = s at every SS/DS junction, so the whole lateral chain is fixed by one
number, and 3.19 ties it to ω3:

    s = ω3 d' cot(ω3 t_ds / 2)      (decreasing from 2 d'/t_ds at ω3 -> 0 to 0 at ω3 -> π/t_ds).

The thesis does not say where s comes from (only that 3.19 is solved for ω3 given ẏ1).
Default design (``lateral_omega=None``): s is chosen so that the uncorrected parabola's vertex
lies on the support foot's centre line (P0 = s t_ss / 4 = u/2 - m: the ZMP reaches the middle
of the foot at mid single support), and ω3 is 3.19's root for that s - but at least π / t_s,
the lateral sway frequency (one left-right cycle per two steps); for narrow stances with long
double supports the centre-line slope is not reachable by a monotone DS cosine, and ω3 = π/t_s
gives a smaller s.  So the default never needs the correction (P0 ≤ u/2 - m < u - m).
``lateral_omega=ω3`` given explicitly (e.g. π / t_s, the DS piece as part of the sway sinusoid)
fixes s through the formula above; for table 7.1 that parabola overshoots the foot by 6.6 cm
and every single support gets the correction - the situation of the thesis' figures 7.3/7.4.
0 < ω3 < π / t_ds is required (ω3 -> π/t_ds: s -> 0, the ZMP stays on the inner edges;
ω3 -> 0: a straight line).

Correction (eq. 3.21, appendix A)
---------------------------------
The parabola peaks at σ_S (d' + P0) + y_c, P0 = s t_ss / 4.  If that is outside the support
foot (P0 > u - m: the uncorrected quadratic leaves the polygon; nowhere else is a correction
applied), δ(τ) is added.  Appendix A's conditions δ(0) = δ'(0) = δ(T) = δ'(T) = 0 (T = t_ss)
leave, among polynomials of degree ≤ 4 (3.21: A t⁴ + B t³ + C t² + D t + E), exactly the
one-parameter family δ(τ) = c τ² (T - τ)²; the fifth condition (the peak) fixes c.  So the
minimal polynomial is the QUARTIC of 3.21; appendix A's "quintic" is a slip - its own argument
("δ̇ = 0 has three solutions, two at the ends, the last one real") is about the cubic δ̇ of a
quartic.  Peak condition (A.1 property 4 read as: the corrected extreme equals the target
y* = outer edge - ``margin``, P* = u - m - margin): with q = τ (T - τ) ∈ [0, T²/4],
σ_S (y - y0) = (s/T) q - k q² (c = -σ_S k), maximal at q = T²/4 (τ = T/2) iff P* ≥ P0/2, giving
k = 16 (P0 - P*) / T⁴; otherwise the maximum is at q = s / (2 k T) on both sides of T/2 and
k = s² / (4 T² P*).  In both cases the corrected curve stays at or beyond y0 on the foot's
side as long as P0 ≤ 4 P* (checked) and touches y* exactly at its maximum.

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

Lateral inset m
---------------
The ZMP leaves the SS/DS junction (x on the rear toe edge, zero x-slope) with lateral speed s;
the DS parallelogram of 3.8/3.13 is bounded there by the line from the rear foot's inner
toe corner to the front foot's outer heel corner, so the via point must sit m inside the inner
edge.  With x = x_l + (x_u - x_l) (1 - cos πr)/2 and y = y_c + σ d' g(r), r = τ / t_ds,
g(r) = cos(ω3 t_ds r + φ3) / cos φ3, the ZMP is inside iff
m g + d (g - 1) + (w/2)(1 - cos πr) ≥ 0, so m = max(margin, max_{g > 0} [d (1 - g) -
(w/2)(1 - cos πr)] / g).

Validation: the trajectory is sampled at ``gait.sample_times()`` and every sample must be in its
"thesis" support polygon (signed distance ≥ -1e-9 m; it is 0 where the thesis puts the ZMP on
a heel or toe edge at a phase boundary); otherwise :class:`InfeasibleGaitError` names the phase.
Nothing is ever clipped.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from heeltoe_model.footstep import LEFT, RIGHT
from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import InfeasibleGaitError, PlanningError
from heeltoe_planner.gait import Gait, Phase

ZMP_MARGIN = 0.005  # lateral inset of the via points / clearance the correction restores [m]
CONTAINMENT_TOL = 1e-9  # allowed negative signed distance of a sample (rounding) [m]

# unified segment formula (per axis):
#   v(τ) = c0 + c1 τ + c2 τ² + cq τ²(T-τ)²  +  A cos(ω max(τ - τ_d, 0) + φ)  +  B exp(-α (τ + τ_o))
_COEFFS = ("c0", "c1", "c2", "cq", "T", "A", "omega", "phi", "tau_d", "B", "alpha", "tau_o")


def _evaluate(c: Mapping[str, np.ndarray | np.float64], tau: np.ndarray, order: int, corrected: bool) -> np.ndarray:
    """The unified segment formula or its derivative ``order`` (0, 1, 2) at τ."""
    T = c["T"]
    cq = c["cq"] if corrected else 0.0
    tp = np.maximum(tau - c["tau_d"], 0.0)
    arg = c["omega"] * tp + c["phi"]
    active = tau >= c["tau_d"]
    ex = c["B"] * np.exp(-c["alpha"] * (tau + c["tau_o"]))
    if order == 0:
        q = tau * (T - tau)
        return c["c0"] + c["c1"] * tau + c["c2"] * tau**2 + cq * q * q + c["A"] * np.cos(arg) + ex
    if order == 1:
        dq = 2.0 * tau * (T - tau) * (T - 2.0 * tau)
        dcos = np.where(active, -c["A"] * c["omega"] * np.sin(arg), 0.0)
        return c["c1"] + 2.0 * c["c2"] * tau + cq * dq + dcos - c["alpha"] * ex
    if order == 2:
        ddq = 2.0 * (T * T - 6.0 * T * tau + 6.0 * tau * tau)
        ddcos = np.where(active, -c["A"] * c["omega"] ** 2 * np.cos(arg), 0.0)
        return 2.0 * c["c2"] + cq * ddq + ddcos + c["alpha"] ** 2 * ex
    raise ValueError(f"order = {order} must be 0, 1 or 2")


@dataclass(frozen=True)
class ZmpSegment:
    """One analytic piece of one ZMP axis on [t0, t1] [s] (τ = t - t0 [s]).

    kind: the phase kind ('start' | 'ss' | 'ds' | 'end'); axis: 'x' | 'y'; form: 'cosine'
    (O + A cos(ω τ + φ), eq. 3.15 / 3.18), 'quadratic' (b0 + b1 τ + b2 τ² [+ c τ²(T-τ)²],
    eq. 3.18 / 3.21), 'exponential' (A + B e^{-α (τ + τ_o)}, eq. 3.22), 'rest_cosine' (the
    start phase: constant, then a cosine from its minimum), 'constant'.  params: the formula's
    constants by the thesis' names; correction: c of δ(τ) = c τ²(T-τ)² [m/s⁴] or None.
    """

    t0: float
    t1: float
    kind: str
    axis: str
    form: str
    phase_index: int
    params: Mapping[str, float] = field(default_factory=dict)
    correction: float | None = None
    coeffs: Mapping[str, float] = field(default_factory=dict, repr=False)

    @property
    def corrected(self) -> bool:
        return self.correction is not None

    def value(self, t: np.ndarray | float, corrected: bool = True) -> np.ndarray:
        """This segment's formula at t (any t: used for one-sided limits at the ends) [m]."""
        return self.derivative(t, 0, corrected)

    def derivative(self, t: np.ndarray | float, order: int = 1, corrected: bool = True) -> np.ndarray:
        """d^order/dt^order of this segment's formula at t [m/s^order]."""
        tau = np.asarray(t, dtype=float) - self.t0
        return _evaluate({k: np.float64(v) for k, v in self.coeffs.items()}, tau, order, corrected)


def _coeffs(**kw: float) -> dict[str, float]:
    c = {k: 0.0 for k in _COEFFS}
    c["T"] = 1.0
    for k, v in kw.items():
        if k not in c:
            raise KeyError(k)
        c[k] = float(v)
    return c


@dataclass(frozen=True, eq=False)
class ZmpTrajectory:
    """Piecewise-analytic reference ZMP of a :class:`Gait` (eq. 3.15-3.22).

    segments: all x segments in time order, then all y segments in time order;
    corrected_segments: indices into ``segments`` of the y SS quadratics that got the
    appendix-A correction; lateral_slope: s [m/s]; lateral_omega: ω3 [rad/s];
    lateral_inset: m [m]; margin [m]; end_residual: |y(duration) - y_c| [m].
    Evaluation is vectorised (one searchsorted + the unified formula per axis).
    """

    gait: Gait
    segments: Sequence[ZmpSegment]
    corrected_segments: Sequence[int]
    margin: float
    lateral_inset: float
    lateral_slope: float
    lateral_omega: float
    end_residual: float
    _tables: Mapping[str, tuple[np.ndarray, dict[str, np.ndarray]]] = field(repr=False, default_factory=dict)

    @property
    def x_segments(self) -> list[ZmpSegment]:
        return [s for s in self.segments if s.axis == "x"]

    @property
    def y_segments(self) -> list[ZmpSegment]:
        return [s for s in self.segments if s.axis == "y"]

    @property
    def corrected_phases(self) -> list[int]:
        """Phase indices (into ``gait.phases``) of the corrected single supports."""
        return [self.segments[i].phase_index for i in self.corrected_segments]

    def _axis(self, axis: str, t: np.ndarray, order: int, corrected: bool) -> np.ndarray:
        starts, table = self._tables[axis]
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
        c = {k: v[idx] for k, v in table.items()}
        return _evaluate(c, t - starts[idx], order, corrected)

    def _eval(self, t: np.ndarray | float, order: int, corrected: bool) -> np.ndarray:
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        tol = 1e-9
        if t_arr.size and (t_arr.min() < -tol or t_arr.max() > self.gait.duration + tol):
            raise PlanningError(f"t in [{t_arr.min()}, {t_arr.max()}] s is outside the plan [0, {self.gait.duration}] s")
        return np.column_stack((self._axis("x", t_arr, order, corrected), self._axis("y", t_arr, order, corrected)))

    def evaluate(self, t: np.ndarray | float) -> np.ndarray:
        """ZMP (x, y) in odom at times t (N,) -> (N, 2) [m]."""
        return self._eval(t, 0, True)

    def derivative(self, t: np.ndarray | float) -> np.ndarray:
        """d/dt of :meth:`evaluate` -> (N, 2) [m/s] (continuous everywhere)."""
        return self._eval(t, 1, True)

    def second_derivative(self, t: np.ndarray | float) -> np.ndarray:
        """d²/dt² of :meth:`evaluate` -> (N, 2) [m/s²] (piecewise; jumps at phase boundaries)."""
        return self._eval(t, 2, True)

    def evaluate_uncorrected(self, t: np.ndarray | float) -> np.ndarray:
        """As :meth:`evaluate` without the appendix-A correction δ(t) (thesis fig. 7.3a / 7.4a)."""
        return self._eval(t, 0, False)


# ---- construction ------------------------------------------------------------------------------


def _half_cosine(x_a: float, x_b: float, T: float) -> tuple[dict[str, float], dict[str, float]]:
    """x(τ) = O + A cos(π τ / T), O = (x_a + x_b)/2, A = (x_a - x_b)/2: eq. 3.16/3.17 with ẋ_a = 0."""
    O, A, omega = 0.5 * (x_a + x_b), 0.5 * (x_a - x_b), math.pi / T
    return {"O": O, "A": A, "omega": omega, "phi": 0.0}, _coeffs(c0=O, A=A, omega=omega)


def cosine_equation_residual(x_a: float, v_a: float, x_b: float, offset: float, omega: float, T: float) -> float:
    """Residual of eq. 3.16 / 3.17 / 3.19 (as corrected above) [m]:
    (x_a - O) cos(ω T) + (v_a / ω) sin(ω T) - (x_b - O)."""
    return (x_a - offset) * math.cos(omega * T) + (v_a / omega) * math.sin(omega * T) - (x_b - offset)


def required_lateral_inset(d: float, w: float, omega3: float, t_ds: float, n_grid: int = 4001) -> float:
    """Smallest m keeping the DS ZMP inside the 3.8/3.13 parallelogram (see module docstring) [m]."""
    phi3 = 0.5 * (math.pi - omega3 * t_ds)
    r = np.linspace(0.0, 0.5, n_grid)[1:]
    g = np.cos(omega3 * t_ds * r + phi3) / math.cos(phi3)
    ok = g > 1e-9
    need = (d * (1.0 - g[ok]) - 0.5 * w * (1.0 - np.cos(math.pi * r[ok]))) / g[ok]
    return float(max(need.max(), 0.0)) if need.size else 0.0


def junction_slope(omega3: float, d_via: float, t_ds: float) -> float:
    """s = ω3 d' cot(ω3 t_ds / 2): eq. 3.19's monotone root solved for the junction slope [m/s]."""
    return omega3 * d_via / math.tan(0.5 * omega3 * t_ds)


def _correction_k(s: float, T: float, p0: float, p_star: float) -> float:
    """k of σ δ = -k τ²(T-τ)² that makes the corrected maximum equal p_star (appendix A) [m/s⁴]."""
    if p_star >= 0.5 * p0:
        return 16.0 * (p0 - p_star) / T**4
    return s * s / (4.0 * T * T * p_star)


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
    lat = _lateral_design(gait, robot, margin, lateral_omega)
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
    tables = {}
    for axis, segs in (("x", xs), ("y", ys)):
        starts = np.array([sg.t0 for sg in segs])
        tables[axis] = (starts, {k: np.array([sg.coeffs[k] for sg in segs]) for k in _COEFFS})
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


@dataclass(frozen=True)
class _Lateral:
    """The lateral design of :func:`interpolate_zmp` (module docstring's notation): mid line
    y_c, σ per side, via-point distance d' = d + m, inset m, junction slope s (eq. 3.19), ω3,
    φ3, the thesis' ω = π / t_s, the uncorrected excursion p0, the allowed one (via point ->
    outer edge) and the corrected one p* (appendix A)."""

    y_c: float
    sigma: Mapping[str, float]
    d_via: float
    m: float
    s: float
    omega3: float
    phi3: float
    omega_thesis: float
    p0: float
    p_allow: float
    p_star: float

    def via(self, side: str) -> float:
        return self.y_c + self.sigma[side] * self.d_via


def _lateral_design(gait: Gait, robot: RobotParams, margin: float, lateral_omega: float | None) -> _Lateral:
    """The lateral inset m and ω3 (eq. 3.19: given, or by default the ω3 ≥ π / t_s that puts the
    single-support parabola's vertex on the foot centre line) and the quantities derived from
    them; raises InfeasibleGaitError if the inset does not fit on the foot (eq. 3.8, 3.13)."""
    p = gait.params
    u = robot.foot_width
    t_ss, t_ds = p.t_ss, p.t_ds
    omega_thesis = math.pi / p.step_time  # lateral sway frequency: one left-right cycle per 2 t_s
    feet0 = gait.phases[0].feet
    y_c = 0.5 * (feet0[LEFT].y + feet0[RIGHT].y)
    half_w = 0.5 * abs(feet0[LEFT].y - feet0[RIGHT].y)
    d = half_w - 0.5 * u  # inner edge from y_c [m]
    w = 2.0 * half_w
    sigma = {LEFT: 1.0 if feet0[LEFT].y > y_c else -1.0, RIGHT: 1.0 if feet0[RIGHT].y > y_c else -1.0}
    if sigma[LEFT] == sigma[RIGHT]:
        raise InfeasibleGaitError("the left and right feet must be on opposite sides of the walking line (eq. 3.3)")

    def inset(omega: float) -> float:
        return max(margin, required_lateral_inset(d, w, omega, t_ds) + 1e-7)

    def centre_omega(m_: float) -> float:
        """ω3 from eq. 3.19 for the slope that puts the parabola's vertex on the foot centre line."""
        target = 4.0 * (0.5 * u - m_) / t_ss
        hi = math.pi / t_ds * (1.0 - 1e-12)
        if target >= junction_slope(omega_thesis, d + m_, t_ds):
            return omega_thesis
        return brentq(lambda o: junction_slope(o, d + m_, t_ds) - target, omega_thesis, hi, xtol=1e-13)

    if lateral_omega is not None:
        omega3 = float(lateral_omega)
        m = inset(omega3)
    else:
        m_safe = inset(omega_thesis)  # the largest inset any ω3 >= π/t_s needs
        m = m_safe
        for _ in range(20):
            omega3 = centre_omega(m)
            m_next = inset(omega3)
            if abs(m_next - m) < 1e-10:
                break
            m = m_next
        omega3 = centre_omega(m)
        if m < inset(omega3):  # no convergence: fall back to the inset that suits every ω3 >= π/t_s
            m = m_safe
            omega3 = centre_omega(m)
    if m + margin >= u:
        raise InfeasibleGaitError(
            f"step_width = {w} m with t_ds = {t_ds} s needs a lateral inset {m:.4f} m; with margin = {margin} m "
            f"it must stay below the foot width u = {u} m (eq. 3.8, 3.13)"
        )
    d_via = d + m
    # eq. 3.19 solved for the junction slope given ω3 (monotone root ω3 t_ds = π - 2 φ3)
    s = junction_slope(omega3, d_via, t_ds)
    return _Lateral(
        y_c=y_c, sigma=sigma, d_via=d_via, m=m, s=s, omega3=omega3, phi3=0.5 * (math.pi - omega3 * t_ds),
        omega_thesis=omega_thesis, p0=s * t_ss / 4.0, p_allow=u - m, p_star=u - m - margin,
    )


def _start_segments(ph: Phase, robot: RobotParams, lat: _Lateral) -> tuple[ZmpSegment, ZmpSegment]:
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
    cf = _coeffs(c0=y_c + sg * amp, A=-sg * amp, omega=om, tau_d=tau_d)
    return x_seg, ZmpSegment(ph.t0, ph.t1, ph.kind, "y", "rest_cosine", ph.index, prm, None, cf)


def _ss_segments(
    ph: Phase, robot: RobotParams, lat: _Lateral, correct: bool, double_support_ratio: float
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
        k = _correction_k(s, T, lat.p0, lat.p_star)
        if s / T * T * T / 4.0 - k * (T * T / 4.0) ** 2 < -m:
            raise InfeasibleGaitError(
                f"the single-support quadratic overshoots the foot by {lat.p0 - lat.p_allow:.4f} m; the appendix-A "
                f"correction would pull it across the inner edge (double_support_ratio = "
                f"{double_support_ratio} too small for lateral_omega = {lat.omega3:.3f} rad/s)"
            )
        corr = -sg * k
        prm["delta_c"] = corr
    cf = _coeffs(c0=b0, c1=b1, c2=b2, cq=corr or 0.0, T=T)
    return x_seg, ZmpSegment(ph.t0, ph.t1, ph.kind, "y", "quadratic", ph.index, prm, corr, cf)


def _ds_segments(ph: Phase, robot: RobotParams, lat: _Lateral) -> tuple[ZmpSegment, ZmpSegment]:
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
    cf = _coeffs(c0=y_c, A=B, omega=omega3, phi=phi3)
    return x_seg, ZmpSegment(ph.t0, ph.t1, ph.kind, "y", "cosine", ph.index, prm, None, cf)


def _end_segments(ph: Phase, gait: Gait, lat: _Lateral) -> tuple[ZmpSegment, ZmpSegment]:
    """DS_N and the end phase: x constant at the feet's midpoint; y the exponential of eq. 3.22
    (A.2) from the last via point to the mid line."""
    x_fin = 0.5 * (ph.feet[LEFT].x + ph.feet[RIGHT].x)
    x_seg = ZmpSegment(ph.t0, ph.t1, ph.kind, "x", "constant", ph.index, {"x": x_fin}, None, _coeffs(c0=x_fin))
    last_ds = gait.phases[-2]
    y_c, d_via = lat.y_c, lat.d_via
    B = lat.sigma[RIGHT] * d_via  # SS_N: the right foot supports (N even)
    alpha = lat.s / d_via
    tau_o = ph.t0 - last_ds.t0
    prm = {"A": y_c, "B": B, "alpha": alpha, "t_ref": last_ds.t0}
    cf = _coeffs(c0=y_c, B=B, alpha=alpha, tau_o=tau_o)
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
