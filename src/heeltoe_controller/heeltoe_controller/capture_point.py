r"""Capture point and footstep adjustment (issue #15, beyond the thesis): pure LIPM functions.

The nodes' step adjustment (:mod:`heeltoe_controller.step_adjust`, :mod:`heeltoe_planner.step_adjust`)
uses its LIPM (ω, ξ) on the deviation from the plan; :func:`adjust_step` (timing and position of
the running swing) is not wired: a plan update can't change the running swing.

Model
-----
The linear inverted pendulum (Kajita 2001): the CoM c (x, y) [m] at constant height z_c over the
ground z = 0 with the centre of pressure (ZMP) p,

    c̈ = ω² (c - p),      ω = √(g / z_c)  [1/s]                                        (LIPM)

Its divergent component of motion, the (instantaneous) capture point (Pratt 2006,
Englsberger 2011)

    ξ = c + ċ / ω                                                                       (CP)

obeys ξ̇ = ω (ξ - p): with p held constant from t = 0,

    ξ(t) = p + (ξ0 - p) e^{ω t}                                                         (CP-t)

and the constant p that takes ξ0 to ξ_T in time T is p = (ξ_T - ξ0 e^{ωT}) / (1 - e^{ωT}).  The
robot can come to rest over a support polygon iff ξ lies in it (a CoP exists that holds ξ, then
c converges to it); here with a ``margin`` [m]: ξ's signed distance to the polygon >= margin.

API
---
* :func:`lipm_omega` (ω), :func:`capture_point` (CP), :func:`capture_point_from_trunk` (CP from
  the measured trunk state: base_link position / velocity as the CoM, z_c its height),
  :func:`capture_point_at` (CP-t), :func:`cop_for_capture_point`;
* :func:`sole_polygon`, :func:`support_region` (the hull of the current stance sole and the
  planned next footstep: the double support after the touchdown), :func:`is_captured`
  (signed distance >= margin), :func:`plan_absorbs` (ξ predicted at the planned touchdown lies in
  that region);
* :class:`StepLimits` (leg reach, lateral step, foot-collision gap, maximum adjustment, swing
  time range; validated, :meth:`StepLimits.from_walk_params` from the planner's limits, the same
  ones :func:`heeltoe_planner.turning.check_footsteps` enforces);
* :func:`adjust_step`: the next footstep and the swing's remaining time -- see its docstring.

Frames: every point is (x, y) in odom [m]; footsteps are :class:`heeltoe_model.footstep.Footstep`
(sole frame at the ankle point on the ground, yaw about +z).  Times in [s].

Which CoP to predict with (measured on the table 7.1 plan)
-----------------------------------------------------------
The plan is not a LIPM: its trunk follows the three-mass / whole-body model (the swing leg's
momentum moves the ZMP) and its ZMP rolls heel to toe.  Predicting the plan's own state with its
current ZMP held constant puts ξ at touchdown metres away at 25 % and 50 % of a single support
(the unpushed plan would be "not absorbed").  Predict with the **plan-equivalent CoP** instead,

    p_eq = cop_for_capture_point(ξ_plan(now), ξ_plan(touchdown), ω, τ_nom)

(ξ_plan from the plan's trunk position and velocity, eq. CP): the unperturbed state then predicts
exactly the plan's touchdown ξ, and a deviation Δξ = ξ - ξ_plan(now) grows as Δξ e^{ωτ} (the LIPM
is linear), so :func:`plan_absorbs` is true all along the unpushed plan and a push shows as its
Δξ.  On the table 7.1 plan ξ_plan(touchdown) lies 9.4 cm inside the double support region.

What the limits leave (table 7.1, max_adjustment 0.3 m, min_swing_time 0.3 s; a sweep of
0.1-0.4 m/s trunk velocity changes at 25/50/75 % of every single support): the 0.6 m step is
already the longest (``step_length``), so a forward push is answered by an earlier touchdown, not
a longer step; a backward push early in the swing needs the swing foot behind the stance foot,
which max_adjustment 0.3 m (fwd >= 0.3 m) does not allow (``captured`` False: raise it for
backward recovery steps); a push towards the stance foot's side needs a crossing step, which the
collision limit forbids -- only the stance foot's CoP (ankle) and the next steps can absorb it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heeltoe_model.footstep import LEFT, RIGHT, Footstep
from heeltoe_model.polygon import convex_hull, polygon_signed_distance
from heeltoe_model.robot import GRAVITY, RobotParams
from heeltoe_model.walk_params import WalkParams

FOOT_CLEARANCE = 0.01  # [m] smallest gap between the soles (= heeltoe_planner.turning.FOOT_CLEARANCE)
CONE_LENGTH = 50.0  # the cone behind ξ (adjust_step) is truncated at 50 x its distance to the stance sole
_EPS = 1e-9


class CapturePointError(ValueError):
    """An input the capture-point functions can't use (the message names the value and the limit)."""


def _finite_xy(name: str, v: object) -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise CapturePointError(f"{name} = {v!r} must be a finite (x, y) pair [m]")
    return a


def lipm_omega(z_c: float, g: float = GRAVITY) -> float:
    """ω = √(g / z_c) [1/s] of the LIPM at CoM height ``z_c`` [m] (eq. LIPM)."""
    if not (math.isfinite(z_c) and z_c > 0.0):
        raise CapturePointError(f"CoM height z_c = {z_c} m must be finite and > 0")
    if not (math.isfinite(g) and g > 0.0):
        raise CapturePointError(f"gravity g = {g} m/s^2 must be finite and > 0")
    return math.sqrt(g / z_c)


def capture_point(c_xy: object, c_dot_xy: object, omega: float) -> np.ndarray:
    """ξ = c + ċ / ω (eq. CP): CoM position ``c_xy`` [m], velocity ``c_dot_xy`` [m/s], ω [1/s]."""
    if not (math.isfinite(omega) and omega > 0.0):
        raise CapturePointError(f"omega = {omega} 1/s must be finite and > 0")
    return _finite_xy("c", c_xy) + _finite_xy("c_dot", c_dot_xy) / omega


def capture_point_from_trunk(p_base: object, v_base: object, z_c: float | None = None,
                             com_offset_xy: object = (0.0, 0.0), g: float = GRAVITY) -> tuple[np.ndarray, float]:
    """(ξ, ω) from the measured trunk state: base_link position ``p_base`` (x, y, z) [m] and
    velocity ``v_base`` (vx, vy[, vz]) [m/s] in odom, the CoM ``com_offset_xy`` [m] from base_link
    (the trunk carries most of the mass: 0 by default), z_c the LIPM height [m] (default: the
    measured base_link height p_base[2], the ground at z = 0)."""
    p = np.asarray(p_base, dtype=float).reshape(-1)
    v = np.asarray(v_base, dtype=float).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise CapturePointError(f"p_base = {p_base!r} must be a finite (x, y, z) [m]")
    if v.shape not in ((2,), (3,)) or not np.all(np.isfinite(v)):
        raise CapturePointError(f"v_base = {v_base!r} must be a finite (vx, vy[, vz]) [m/s]")
    omega = lipm_omega(float(p[2]) if z_c is None else float(z_c), g)
    c = p[:2] + _finite_xy("com_offset_xy", com_offset_xy)
    return capture_point(c, v[:2], omega), omega


def capture_point_at(xi0: object, cop: object, omega: float, t: float) -> np.ndarray:
    """ξ(t) = p + (ξ0 - p) e^{ω t} (eq. CP-t): the capture point after ``t`` [s] >= 0 with the CoP
    held at ``cop``."""
    if not (math.isfinite(t) and t >= 0.0):
        raise CapturePointError(f"t = {t} s must be finite and >= 0")
    if not (math.isfinite(omega) and omega > 0.0):
        raise CapturePointError(f"omega = {omega} 1/s must be finite and > 0")
    p = _finite_xy("cop", cop)
    return p + (_finite_xy("xi0", xi0) - p) * math.exp(omega * t)


def cop_for_capture_point(xi0: object, xi_target: object, omega: float, t: float) -> np.ndarray:
    """The constant CoP p [m] that takes ξ0 to ``xi_target`` in ``t`` [s] > 0:
    p = (ξ_T - ξ0 e^{ωt}) / (1 - e^{ωt}) (eq. CP-t solved for p)."""
    if not (math.isfinite(t) and t > 0.0):
        raise CapturePointError(f"t = {t} s must be finite and > 0")
    if not (math.isfinite(omega) and omega > 0.0):
        raise CapturePointError(f"omega = {omega} 1/s must be finite and > 0")
    e = math.exp(omega * t)
    return (_finite_xy("xi_target", xi_target) - _finite_xy("xi0", xi0) * e) / (1.0 - e)


def sole_polygon(foot: Footstep, robot: RobotParams, margin: float = 0.0) -> np.ndarray:
    """The sole rectangle of ``foot`` in odom, CCW (4, 2) [m], shrunk by ``margin`` [m] on every side."""
    hw = 0.5 * robot.foot_width
    if not (math.isfinite(margin) and 0.0 <= margin < min(hw, 0.5 * robot.foot_length)):
        raise CapturePointError(f"margin = {margin} m must be in [0, {min(hw, 0.5 * robot.foot_length)}) m "
                                "(half the sole's width / length)")
    h, t = robot.heel_offset + margin, robot.toe_offset - margin
    w = hw - margin
    return foot.to_world(np.array([[h, -w], [t, -w], [t, w], [h, w]]))


def support_region(stance: Footstep, next_step: Footstep, robot: RobotParams) -> np.ndarray:
    """The double support after ``next_step`` lands: the convex hull of both soles, CCW (K, 2) [m]."""
    return convex_hull(np.vstack((stance.corners(robot), next_step.corners(robot))))


def is_captured(xi: object, polygon: np.ndarray, margin: float = 0.0) -> bool:
    """ξ lies in the convex CCW ``polygon`` at least ``margin`` [m] inside its edges (a negative
    margin: at most that far outside)."""
    if not math.isfinite(margin):
        raise CapturePointError(f"margin = {margin} m must be finite")
    return bool(polygon_signed_distance(polygon, _finite_xy("xi", xi)[None, :])[0] >= margin - _EPS)


def plan_absorbs(xi0: object, cop: object, omega: float, t_remaining: float, stance: Footstep,
                 next_step: Footstep, robot: RobotParams, margin: float) -> bool:
    """The planned footsteps absorb the state: ξ predicted at the planned touchdown (eq. CP-t, the
    CoP held at ``cop`` for ``t_remaining`` [s]) lies in :func:`support_region` of the stance
    foot and the planned ``next_step`` with ``margin`` [m]."""
    xi_td = capture_point_at(xi0, cop, omega, t_remaining)
    return is_captured(xi_td, support_region(stance, next_step, robot), margin)


@dataclass(frozen=True)
class StepLimits:
    """What the swing leg can do, relative to the stance foot's sole frame.

    max_step_length [m]: |forward| of the new footstep (check_footsteps: ``step_length``);
    max_width [m]: largest lateral distance between the sole frames (``step_width +
    max_lateral_step``); min_width [m]: smallest (foot width + the collision gap, parallel feet);
    max_adjustment [m]: largest move of the footstep from the planned one, per axis of the stance
    frame; min_swing_time, nominal_swing_time [s]: the swing may be shortened down to
    min_swing_time, not lengthened beyond the plan's.
    """

    max_step_length: float
    max_width: float
    min_width: float
    max_adjustment: float
    min_swing_time: float
    nominal_swing_time: float

    def __post_init__(self) -> None:
        for name in ("max_step_length", "max_width", "min_width", "max_adjustment", "min_swing_time",
                     "nominal_swing_time"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise CapturePointError(f"{name} = {v!r} must be finite and >= 0")
        if self.max_width <= self.min_width:
            raise CapturePointError(f"max_width = {self.max_width} m must exceed min_width = {self.min_width} m")
        if self.nominal_swing_time <= 0.0 or self.min_swing_time > self.nominal_swing_time:
            raise CapturePointError(f"min_swing_time = {self.min_swing_time} s must be in [0, nominal_swing_time = "
                                    f"{self.nominal_swing_time} s] and nominal_swing_time > 0")

    @classmethod
    def from_walk_params(cls, params: WalkParams, robot: RobotParams, max_adjustment: float = 0.3,
                         min_swing_time: float | None = None) -> StepLimits:
        """The planner's limits (``step_length``, ``step_width + max_lateral_step``, the foot width
        + FOOT_CLEARANCE), nominal swing = t_ss, min_swing_time default t_ss / 2."""
        return cls(max_step_length=params.step_length, max_width=params.step_width + params.max_lateral_step,
                   min_width=robot.foot_width + FOOT_CLEARANCE, max_adjustment=max_adjustment,
                   min_swing_time=0.5 * params.t_ss if min_swing_time is None else min_swing_time,
                   nominal_swing_time=params.t_ss)


@dataclass(frozen=True)
class StepAdjustment:
    """Result of :func:`adjust_step`.

    footstep: where the swing foot lands (the planned one when ``adjusted`` is False);
    swing_time [s]: the swing's new total duration; t_remaining [s]: from now to touchdown;
    xi_touchdown: ξ predicted at touchdown (eq. CP-t) [m]; captured: ξ_touchdown lies in the double
    support region (:func:`support_region`) of the stance foot and ``footstep``, with the margin;
    False means no footstep within the limits captures it (the step returned is the closest one,
    at the shortest swing): a fall is to be expected.
    """

    footstep: Footstep
    swing_time: float
    t_remaining: float
    xi_touchdown: np.ndarray
    captured: bool
    adjusted: bool


def _to_frame(frame: Footstep, pts: np.ndarray) -> np.ndarray:
    c, s = math.cos(frame.yaw), math.sin(frame.yaw)
    d = np.atleast_2d(pts) - np.array([frame.x, frame.y])
    return np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]))


def _clip(poly: np.ndarray, n: np.ndarray, d: float) -> np.ndarray:
    """Sutherland-Hodgman: the part of the convex polygon ``poly`` with n . x <= d."""
    out: list[np.ndarray] = []
    k = len(poly)
    for i in range(k):
        a, b = poly[i], poly[(i + 1) % k]
        fa, fb = float(n @ a) - d, float(n @ b) - d
        if fa <= _EPS:
            out.append(a)
        if (fa < -_EPS and fb > _EPS) or (fa > _EPS and fb < -_EPS):
            out.append(a + (b - a) * (fa / (fa - fb)))
    return np.array(out) if out else np.zeros((0, 2))


def _closest_in_polygon(poly: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The point of the convex polygon ``poly`` (possibly degenerate) closest to ``q``."""
    if len(poly) >= 3 and polygon_signed_distance(convex_hull(poly), q[None, :])[0] >= 0.0:
        return q.copy()
    best, best_d = poly[0], math.inf
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        e = b - a
        ee = float(e @ e)
        s = 0.0 if ee < 1e-24 else min(1.0, max(0.0, float((q - a) @ e) / ee))
        p = a + s * e
        dist = float(np.hypot(*(q - p)))
        if dist < best_d:
            best, best_d = p, dist
    return np.asarray(best, dtype=float)


def _clamped(stance: Footstep, f: np.ndarray, fwd: tuple[float, float], lat: tuple[float, float],
             planned: Footstep) -> Footstep:
    """The footstep at f [m] (odom), its stance-frame coordinates clamped into the box fwd x lat
    (removes the clipping's rounding: the limits hold exactly)."""
    u, v = _to_frame(stance, f)[0]
    u, v = min(max(u, fwd[0]), fwd[1]), min(max(v, lat[0]), lat[1])
    x, y = stance.to_world(np.array([[u, v]]))[0]
    return Footstep(float(x), float(y), planned.yaw, planned.side)


def _halfplanes(poly: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """Edges of a convex CCW polygon as (outward normal n, d): inside is n . x <= d."""
    out = []
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        e = b - a
        n = np.array([e[1], -e[0]]) / max(1e-15, float(np.hypot(*e)))
        out.append((n, float(n @ a)))
    return out


def adjust_step(xi0: object, cop: object, omega: float, stance: Footstep, planned: Footstep, t_elapsed: float,
                limits: StepLimits, robot: RobotParams, margin: float = 0.02) -> StepAdjustment:
    r"""The next footstep and swing duration that capture ξ (a pure function of the state).

    Inputs: ξ0 = the capture point now [m] (:func:`capture_point_from_trunk`), ``cop`` the CoP [m]
    the stance foot holds until touchdown (e.g. the measured ZMP, or where the plan's ZMP is), ω
    [1/s], the ``stance`` foot, the ``planned`` footstep of the swing foot, ``t_elapsed`` [s] of
    the swing so far, the leg ``limits``, the robot (sole size) and the ``margin`` [m].

    Captured at touchdown means: ξ(τ) lies in the double support after it, hull(S ∪ (f + B)),
    S the stance sole and B the new sole about its frame f, both shrunk by the margin (a subset of
    the full soles' hull eroded by the margin).  ξ(τ) moves on the ray p + (ξ0 - p) s,
    s = e^{ωτ} >= 1 (eq. CP-t).

    1. Planned timing T_nom = limits.nominal_swing_time, remaining τ_nom = T_nom - t_elapsed.  If
       :func:`plan_absorbs` (ξ(τ_nom) in the region of ``stance`` and ``planned``): the plan stands
       (``adjusted`` False).
    2. Otherwise the footstep may move within F = {stance frame: |fwd| <= max_step_length,
       σ lat ∈ [min_width, max_width], each axis within max_adjustment of the planned footstep}
       (σ = +1 for a left swing foot; the yaw is kept).  The ξ some f ∈ F captures form the convex
       set hull(S ∪ (F ⊕ B)) (ξ = (1 - λ) s + λ (f + b)), so the s for which ξ(s) is in it form an
       interval, found in closed form edge by edge; the swing keeps the latest such touchdown
       within [τ_min, τ_nom], τ_min = max(min_swing_time - t_elapsed, 0): τ = ln(s*) / ω.
    3. The footsteps that capture ξ_T = ξ(τ) are f ∈ F ∩ (K - B), K = ξ_T + cone(ξ_T - S) (the
       points behind ξ_T seen from the stance sole: f + B must reach into it), a convex set; f is
       its point closest to the planned footstep (the smallest move).

    If no τ in [τ_min, τ_nom] works, the swing is the shortest (ξ diverges least) and f the point
    of F whose shrunk sole is closest to ξ(τ_min): ``captured`` False.  Swing-path collisions are
    not checked here (the planner's :func:`heeltoe_planner.turning.check_footsteps` does, on the
    spliced plan; with parallel feet every f in F passes it).  Raises :class:`CapturePointError`
    for bad inputs (naming the value) and when the limits leave no footstep within
    max_adjustment of the planned one.
    """
    xi0_a, p = _check_adjust_inputs(xi0, cop, omega, stance, planned, t_elapsed, limits)
    tau_nom = max(0.0, limits.nominal_swing_time - t_elapsed)
    tau_min = min(tau_nom, max(0.0, limits.min_swing_time - t_elapsed))
    xi_nom = capture_point_at(xi0_a, p, omega, tau_nom)
    if is_captured(xi_nom, support_region(stance, planned, robot), margin):
        return StepAdjustment(planned, limits.nominal_swing_time, tau_nom, xi_nom, True, False)

    fwd, lat, F = _reachable_footsteps(stance, planned, limits)
    B = sole_polygon(Footstep(0.0, 0.0, planned.yaw, planned.side), robot, margin)  # about the sole frame
    S = sole_polygon(stance, robot, margin)
    region = convex_hull(np.vstack((S, np.array([f + b for f in F for b in B]))))

    # ray p + (xi0 - p) s against the region's half-planes: the interval of s
    d = xi0_a - p
    s_lo, s_hi = _ray_interval(region, p, d)
    e_min, e_nom = math.exp(omega * tau_min), math.exp(omega * tau_nom)
    lo, hi = max(s_lo, e_min), min(s_hi, e_nom)
    target = np.array([planned.x, planned.y])
    if lo <= hi + 1e-12:
        s_star = max(lo, hi)  # the latest touchdown (hi), or lo if rounding put hi just below it
        tau = math.log(s_star) / omega
        xi_td = p + d * s_star
        f = _capturing_footstep(xi_td, S, F, B, target)
        step = _clamped(stance, f, fwd, lat, planned)
        captured = is_captured(xi_td, support_region(stance, step, robot), margin - 1e-7)
        return StepAdjustment(step, t_elapsed + tau, tau, xi_td, captured, True)
    # not capturable within the limits: shortest swing, the footstep whose shrunk sole is nearest ξ
    tau = tau_min
    xi_td = p + d * e_min
    f = _closest_in_polygon(F, xi_td - B.mean(axis=0))
    step = _clamped(stance, f, fwd, lat, planned)
    return StepAdjustment(step, t_elapsed + tau, tau, xi_td, False, True)


def _check_adjust_inputs(xi0: object, cop: object, omega: float, stance: Footstep, planned: Footstep,
                         t_elapsed: float, limits: StepLimits) -> tuple[np.ndarray, np.ndarray]:
    """:func:`adjust_step`'s input checks (:class:`CapturePointError` naming the value); (ξ0, cop)."""
    if stance.side not in (LEFT, RIGHT) or planned.side not in (LEFT, RIGHT) or stance.side == planned.side:
        raise CapturePointError(f"stance side {stance.side!r} and planned side {planned.side!r} must be the two feet")
    if not (math.isfinite(t_elapsed) and 0.0 <= t_elapsed <= limits.nominal_swing_time + _EPS):
        raise CapturePointError(f"t_elapsed = {t_elapsed} s must be in [0, nominal_swing_time = "
                                f"{limits.nominal_swing_time} s]")
    if not (math.isfinite(omega) and omega > 0.0):
        raise CapturePointError(f"omega = {omega} 1/s must be finite and > 0")
    return _finite_xy("xi0", xi0), _finite_xy("cop", cop)


def _reachable_footsteps(stance: Footstep, planned: Footstep, limits: StepLimits
                         ) -> tuple[tuple[float, float], tuple[float, float], np.ndarray]:
    """The reachable footstep positions F of :func:`adjust_step` step 2, a box in the stance
    frame: its forward and lateral ranges [m] and its corners in the world (4, 2), CCW."""
    sigma = 1.0 if planned.side == LEFT else -1.0
    pf, pl = _to_frame(stance, np.array([planned.x, planned.y]))[0]
    a = limits.max_adjustment
    fwd = (max(-limits.max_step_length, pf - a), min(limits.max_step_length, pf + a))
    lat_abs = (limits.min_width, limits.max_width)
    lat = (lat_abs[0], lat_abs[1]) if sigma > 0 else (-lat_abs[1], -lat_abs[0])
    lat = (max(lat[0], pl - a), min(lat[1], pl + a))
    if fwd[0] > fwd[1] + _EPS or lat[0] > lat[1] + _EPS:
        raise CapturePointError(f"no footstep within max_adjustment = {a} m of the planned one ({pf:.4f}, {pl:.4f}) m "
                                f"(stance frame) is in reach: |fwd| <= {limits.max_step_length} m, "
                                f"|lateral| in [{lat_abs[0]}, {lat_abs[1]}] m")
    box = np.array([[fwd[0], lat[0]], [fwd[1], lat[0]], [fwd[1], lat[1]], [fwd[0], lat[1]]])
    return fwd, lat, stance.to_world(box)  # CCW (a rotation keeps the orientation)


def _ray_interval(region: np.ndarray, p: np.ndarray, d: np.ndarray) -> tuple[float, float]:
    """The interval [s_lo, s_hi] of s >= 1 for which p + d s lies in the convex ``region``
    (empty: s_lo > s_hi), edge by edge."""
    s_lo, s_hi = 1.0, math.inf
    for n, off in _halfplanes(region):
        k, c0 = float(n @ d), off - float(n @ p)  # n.p + s k <= off
        if abs(k) < 1e-15:
            if c0 < -_EPS:
                s_lo, s_hi = math.inf, -math.inf
        elif k > 0:
            s_hi = min(s_hi, c0 / k)
        else:
            s_lo = max(s_lo, c0 / k)
    return s_lo, s_hi


def _capturing_footstep(xi_td: np.ndarray, S: np.ndarray, F: np.ndarray, B: np.ndarray, target: np.ndarray
                        ) -> np.ndarray:
    """:func:`adjust_step` step 3: the point of F ∩ (K - B), K = ξ_T + cone(ξ_T - S), closest to
    ``target`` (any f ∈ F when the stance sole S holds ξ_T; F's point nearest ξ_T if empty)."""
    if is_captured(xi_td, S, 0.0):  # the stance sole holds it: any footstep does
        return _closest_in_polygon(F, target)
    far = xi_td + CONE_LENGTH * (xi_td - S)  # K = ξ_T + cone(ξ_T - S), truncated
    K = np.vstack((xi_td[None, :], far))
    Q = convex_hull(np.array([k - b for k in K for b in B]))
    for n, off in _halfplanes(F):
        Q = _clip(Q, n, off + 1e-9)
        if len(Q) == 0:
            break
    return _closest_in_polygon(Q, target) if len(Q) else _closest_in_polygon(F, xi_td)
