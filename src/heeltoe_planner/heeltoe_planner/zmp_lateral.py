r"""The lateral design of the reference ZMP (thesis section 3.3, eq. 3.18-3.21, appendix A).

Notation as in :mod:`heeltoe_planner.zmp_interpolation`: σ = +1 for the left foot, -1 for the
right one; y_c = the mid line between the feet; d = w/2 - u/2 the distance of a foot's inner edge
from y_c; d' = d + m the via-point distance, m the lateral inset (``lateral_inset``, ≥ ``margin``);
the via points y0 = y1 = σ_S d' + y_c of the support foot S (eq. 3.14).  :func:`lateral_design`
fixes m, the junction slope s and ω3 of one walk (:class:`LateralDesign`); the segments of
:func:`heeltoe_planner.zmp_interpolation.interpolate_zmp` are built from it.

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

Lateral inset m
---------------
The ZMP leaves the SS/DS junction (x on the rear toe edge, zero x-slope) with lateral speed s;
the DS parallelogram of 3.8/3.13 is bounded there by the line from the rear foot's inner
toe corner to the front foot's outer heel corner, so the via point must sit m inside the inner
edge.  With x = x_l + (x_u - x_l) (1 - cos πr)/2 and y = y_c + σ d' g(r), r = τ / t_ds,
g(r) = cos(ω3 t_ds r + φ3) / cos φ3, the ZMP is inside iff
m g + d (g - 1) + (w/2)(1 - cos πr) ≥ 0, so m = max(margin, max_{g > 0} [d (1 - g) -
(w/2)(1 - cos πr)] / g).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from heeltoe_model.footstep import LEFT, RIGHT
from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import InfeasibleGaitError
from heeltoe_planner.gait import Gait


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


def correction_k(s: float, T: float, p0: float, p_star: float) -> float:
    """k of σ δ = -k τ²(T-τ)² that makes the corrected maximum equal p_star (appendix A) [m/s⁴]."""
    if p_star >= 0.5 * p0:
        return 16.0 * (p0 - p_star) / T**4
    return s * s / (4.0 * T * T * p_star)


@dataclass(frozen=True)
class LateralDesign:
    """The lateral design of :func:`~heeltoe_planner.zmp_interpolation.interpolate_zmp` (module docstring's notation): mid line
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


def lateral_design(gait: Gait, robot: RobotParams, margin: float, lateral_omega: float | None) -> LateralDesign:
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
    return LateralDesign(
        y_c=y_c, sigma=sigma, d_via=d_via, m=m, s=s, omega3=omega3, phi3=0.5 * (math.pi - omega3 * t_ds),
        omega_thesis=omega_thesis, p0=s * t_ss / 4.0, p_allow=u - m, p_star=u - m - margin,
    )
