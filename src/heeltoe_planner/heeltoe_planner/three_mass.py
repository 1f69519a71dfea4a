"""Trunk trajectory of the three-mass model from the reference ZMP (thesis 2.2, 4.2, eq. 4.3-4.9).

Three point masses (2.2): the two feet, each carrying the whole leg ``m_leg`` at its ankle point
(the support foot m1 and the swing foot m3 of the thesis -- which is which changes every step,
and the equation below does not care), and the trunk ``m2 = M - 2 m_leg`` at base_link, at the
constant height ``z2 = h`` (4.2: "the change of height of the trunk is very small").  The ZMP of
the three masses is eq. (2.3)-(2.4)::

    p_x = Σ m_i ((z̈_i + g) x_i - z_i ẍ_i) / Σ m_i (z̈_i + g)                     (2.3)

With the feet's trajectories known (:mod:`heeltoe_planner.swing`: eq. 4.5 in single support,
the rotations of eq. 4.8 in double support, their z accelerations included), requiring p = the
reference ZMP p_ref and solving for the trunk gives, per axis (x shown, y alike with ÿ_f = 0)::

    m2 (g x2 - h ẍ2) = D p_ref - G,                                                 (★)
    D = m2 g + Σ_f m_f (z̈_f + g),        G = Σ_f m_f ((z̈_f + g) x_f - z_f ẍ_f)

which is eq. (4.4) in single support (the swing foot at constant height z_e, the support foot
at rest on the ground) and eq. (4.7) in double support (both feet rotating).  Note that (4.3),
(4.4) and (4.6) write ``M g p`` for ``D p``: exact only while the feet have no vertical
acceleration; we keep the full denominator of (2.3), as (4.7) does.

(★) is the linear inverted pendulum with a forcing term; its homogeneous solutions
``e^{±ωt}``, ``ω = √(g/h)``, include an unstable one, so integrating it forward from the
initial state diverges (the thesis' "analytic functions ... with respect to time" per phase have
the same problem at every phase boundary).  We solve it as ONE boundary value problem over the
whole walk instead: on the sample grid ``t_k`` (spacings ``h1 = t_k - t_{k-1}``,
``h2 = t_{k+1} - t_k``) the exact discrete second derivative

    ẍ_k = 2 [ (x_{k+1} - x_k)/h2 - (x_k - x_{k-1})/h1 ] / (h1 + h2)

turns (★) at the interior samples into a tridiagonal linear system, closed by the boundary
conditions ``x_0 = x_start`` and ``x_{N-1} = x_end`` (the stand pose) and solved with
``scipy.linalg.solve_banded`` in O(N).

**At rest at both ends.**  A second-order BVP takes two boundary conditions; "start and end at
rest" asks for four (position AND zero velocity at each end).  For a given p_ref the Dirichlet
solution generally starts with a velocity jump (the LIPM must move its COM away from the ZMP
before it can follow it), so exact rest-to-rest tracking of an arbitrary reference is
impossible.  We add the two missing degrees of freedom where the thesis leaves room -- the
start and end phases, in which both feet are flat and the support polygon is largest: the
reference is corrected by ``c_s β_s(t) + c_e β_e(t)`` with ``β_s = sin²(π t / t_start)`` on the
start phase and ``β_e`` likewise on the end phase (zero with zero slope at the phase ends, so
the corrected ZMP stays C¹), and ``c_s, c_e`` (per axis) are chosen so that ``x_1 = x_0`` and
``x_{N-1} = x_{N-2}`` -- then (★) also holds at the end samples with a resting ghost sample
outside the walk.  If the reference does not start or end exactly on the stand point (the end
phase's exponential of eq. 3.22 only approaches it), the difference is blended in over the
start / end phase with a quintic smoothstep first, so that the last sample's ZMP is the stand
point too.  By linearity this is three banded solves (reference, β_s, β_e) and a 2×2
system.  This is the anticipatory shift of the centre of pressure humans make before the first
step (it moves toward the swing foot first); the corrected ZMP is the plan's reference.

:func:`zmp_to_com` is the same BVP for a single mass (foot masses zero: the cart-table model,
``x - (h/g) ẍ = p``), used by the Drake comparison benchmark.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypedDict, Unpack

import numpy as np
from scipy.linalg import solve_banded

from heeltoe_model.finite_difference import first_difference, second_difference
from heeltoe_model.robot import GRAVITY
from heeltoe_model.walk_params import PlanningError


@dataclass(frozen=True)
class PointMass:
    """A point mass with a sampled trajectory: mass [kg], pos/acc (N, 3) [m], [m/s²]."""

    mass: float
    pos: np.ndarray
    acc: np.ndarray


@dataclass(frozen=True)
class TrunkSolution:
    """Trunk (m2) trajectory of the BVP (★): pos/vel/acc (N, 3) in odom, z = h.

    zmp: (N, 2) the reference the trunk tracks (p_ref plus the rest correction) [m];
    correction: (N, 2) that correction [m]; coefficients: (2, 2) [[c_s,x, c_e,x], [c_s,y, c_e,y]] [m];
    snap: (2, 2) rows start, end: the stand point minus p_ref at t[0] / t[-1] [m], blended in
    with ``ρ`` (see :func:`rest_correction`); start_time, end_time, duration [s] (0 without rest).
    """

    t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    zmp: np.ndarray
    correction: np.ndarray
    coefficients: np.ndarray
    snap: np.ndarray
    start_time: float = 0.0
    end_time: float = 0.0
    duration: float = 0.0

    def correction_at(self, t: np.ndarray) -> np.ndarray:
        """The rest correction (N, 2) [m] evaluated in closed form at any times t."""
        if self.duration == 0.0:
            return np.zeros((np.size(t), 2))
        return rest_correction(t, self.start_time, self.end_time, self.duration, self.coefficients, self.snap)


def _operator(t: np.ndarray, h: float, g: float) -> np.ndarray:
    """Banded (1, 1) form of ``g x - h ẍ`` at the interior rows and identity at the end rows."""
    n = t.size
    dt = np.diff(t)
    h1, h2 = dt[:-1], dt[1:]
    ab = np.zeros((3, n))
    lower = -h * 2.0 / (h1 * (h1 + h2))
    upper = -h * 2.0 / (h2 * (h1 + h2))
    diag = g + h * 2.0 / (h1 * h2)
    ab[1, 1:-1] = diag
    ab[0, 2:] = upper  # superdiagonal: ab[0, j] = A[j-1, j]
    ab[2, :-2] = lower  # subdiagonal: ab[2, j] = A[j+1, j]
    ab[1, 0] = ab[1, -1] = 1.0
    return ab


def rest_bases(t: np.ndarray, start_time: float, end_time: float, duration: float | None = None) -> np.ndarray:
    """β_s, β_e (N, 2): sin² bumps over the start phase [0, t_start] and end phase [T - t_end, T]
    (T = ``duration``, default t[-1])."""
    t = np.asarray(t, dtype=float)
    T = float(t[-1]) if duration is None else float(duration)
    bs = np.where(t <= start_time, np.sin(np.pi * np.clip(t / start_time, 0.0, 1.0)) ** 2, 0.0)
    te0 = T - end_time
    be = np.where(t >= te0, np.sin(np.pi * np.clip((t - te0) / end_time, 0.0, 1.0)) ** 2, 0.0)
    return np.stack([bs, be], axis=1)


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)


def snap_blends(t: np.ndarray, start_time: float, end_time: float, duration: float | None = None) -> np.ndarray:
    """ρ_s, ρ_e (N, 2): 1 -> 0 over the start phase and 0 -> 1 over the end phase (quintic
    smoothstep, C² with the rest of the reference)."""
    t = np.asarray(t, dtype=float)
    T = float(t[-1]) if duration is None else float(duration)
    return np.stack([1.0 - _smoothstep(t / start_time), _smoothstep((t - (T - end_time)) / end_time)], axis=1)


def rest_correction(
    t: np.ndarray, start_time: float, end_time: float, duration: float, coefficients: np.ndarray, snap: np.ndarray
) -> np.ndarray:
    """``Σ_j c_j β_j(t) + Σ_j snap_j ρ_j(t)`` (N, 2) [m]: the reference correction of :func:`solve_trunk`."""
    B = rest_bases(t, start_time, end_time, duration)
    P = snap_blends(t, start_time, end_time, duration)
    return B @ np.asarray(coefficients).T + P @ np.asarray(snap)


def rest_bases_derivatives(
    t: np.ndarray, start_time: float, end_time: float, duration: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """First and second time derivatives of :func:`rest_bases` (N, 2) each."""
    t = np.asarray(t, dtype=float)
    T = float(t[-1]) if duration is None else float(duration)
    d1 = np.zeros((t.size, 2))
    d2 = np.zeros((t.size, 2))
    for j, (t0, dur) in enumerate(((0.0, start_time), (T - end_time, end_time))):
        inside = (t >= t0) & (t <= t0 + dur)
        w = np.pi / dur
        arg = w * (t[inside] - t0)
        d1[inside, j] = w * np.sin(2.0 * arg)  # d/dt sin²(w τ) = w sin(2 w τ)
        d2[inside, j] = 2.0 * w * w * np.cos(2.0 * arg)
    return d1, d2


def solve_trunk(
    t: np.ndarray,
    zmp_ref: np.ndarray,
    feet: Sequence[PointMass],
    trunk_mass: float,
    trunk_height: float,
    start_xy: Sequence[float],
    end_xy: Sequence[float],
    *,
    start_time: float | None = None,
    end_time: float | None = None,
    g: float = GRAVITY,
) -> TrunkSolution:
    """Solve the BVP (★) for the trunk on the grid ``t`` (N,) [s].

    zmp_ref (N, 2) [m]; feet: the foot masses with their trajectories; trunk_mass m2 [kg];
    trunk_height h [m]; start_xy / end_xy: the trunk's x, y at t[0] / t[-1] [m].  With
    ``start_time`` and ``end_time`` [s] given, the reference is corrected in those phases so
    the trunk starts and ends at rest (module docstring); otherwise plain Dirichlet conditions.
    """
    t = np.asarray(t, dtype=float)
    zmp_ref = np.asarray(zmp_ref, dtype=float)
    _check_bvp("solve_trunk", 4, t, zmp_ref, trunk_mass, trunk_height)
    m2, h = float(trunk_mass), float(trunk_height)
    D, G = _force_terms(t, feet, m2, g)
    rest = start_time is not None and end_time is not None
    snap = np.zeros((2, 2))
    ref = zmp_ref
    if rest:
        # the reference must start and end on the stand point for the trunk to rest there
        snap = np.array([np.asarray(start_xy, float) - zmp_ref[0], np.asarray(end_xy, float) - zmp_ref[-1]])
        ref = zmp_ref + snap_blends(t, float(start_time), float(end_time)) @ snap  # type: ignore[arg-type]
    cols = [(D[:, None] * ref - G) / m2]
    if rest:
        B = rest_bases(t, float(start_time), float(end_time))  # type: ignore[arg-type]
        cols.append(D[:, None] * B / m2)
    sol = _solve_bvp(t, h, g, np.concatenate(cols, axis=1), start_xy, end_xy)
    base = sol[:, 0:2]
    correction = ref - zmp_ref
    coeffs = np.zeros((2, 2))
    if rest:
        Xs, Xe = sol[:, 2], sol[:, 3]
        A = np.array([[Xs[1] - Xs[0], Xe[1] - Xe[0]], [Xs[-1] - Xs[-2], Xe[-1] - Xe[-2]]])
        for ax in range(2):
            b = -np.array([base[1, ax] - base[0, ax], base[-1, ax] - base[-2, ax]])
            c = np.linalg.solve(A, b)
            coeffs[ax] = c
            base[:, ax] = base[:, ax] + c[0] * Xs + c[1] * Xe
            correction[:, ax] += c[0] * B[:, 0] + c[1] * B[:, 1]
    times = (float(start_time), float(end_time), float(t[-1])) if rest else (0.0, 0.0, 0.0)  # type: ignore[arg-type]
    return _trunk_solution(t, base, h, zmp_ref, correction, coeffs, snap, times)


def multi_mass_zmp(masses: Sequence[PointMass], g: float = GRAVITY) -> np.ndarray:
    """ZMP (N, 2) [m] of point masses, eq. (2.1)-(2.2) / (2.3)-(2.4) with z accelerations."""
    num: float | np.ndarray = 0.0
    den: float | np.ndarray = 0.0
    for m in masses:
        fz = m.mass * (m.acc[:, 2] + g)
        num = num + np.stack(
            [fz * m.pos[:, 0] - m.mass * m.pos[:, 2] * m.acc[:, 0], fz * m.pos[:, 1] - m.mass * m.pos[:, 2] * m.acc[:, 1]],
            axis=1,
        )
        den = den + fz
    return num / np.asarray(den)[:, None]


class RestOptions(TypedDict, total=False):
    """The keyword options of :func:`solve_trunk` that :func:`zmp_to_com` passes on."""

    start_time: float | None
    end_time: float | None
    g: float


def zmp_to_com(
    t: np.ndarray, zmp_ref: np.ndarray, height: float, start_xy: Sequence[float], end_xy: Sequence[float],
    **options: Unpack[RestOptions],
) -> TrunkSolution:
    """Single-mass variant (foot masses zero): the cart-table COM ``x - (h/g) ẍ = p`` as a BVP;
    ``options``: ``start_time``, ``end_time`` and ``g`` as for :func:`solve_trunk`."""
    return solve_trunk(t, zmp_ref, (), 1.0, height, start_xy, end_xy, **options)


def omega(height: float, g: float = GRAVITY) -> float:
    """ω = √(g/h) [1/s], the LIPM's time constant inverse."""
    return math.sqrt(g / height)


def continuation_bases(t: np.ndarray, splice_time: float, bump_time: float) -> tuple[np.ndarray, np.ndarray]:
    """β_c, ρ_c (N,) of :func:`solve_trunk_continued`: the sin² bump ``sin²(π (t - t_s) / T_b)``
    on [t_s, t_s + T_b] (zero with zero slope at both ends) and the snap blend 1 -> 0 over the
    same window (quintic smoothstep), both zero before t_s and after the window."""
    t = np.asarray(t, dtype=float)
    u = (t - float(splice_time)) / float(bump_time)
    inside = (u >= 0.0) & (u <= 1.0)
    beta = np.where(inside, np.sin(np.pi * np.clip(u, 0.0, 1.0)) ** 2, 0.0)
    rho = np.where(u >= 0.0, 1.0 - _smoothstep(u), 0.0)
    return beta, rho


def solve_trunk_continued(
    t: np.ndarray,
    zmp_ref: np.ndarray,
    feet: Sequence[PointMass],
    trunk_mass: float,
    trunk_height: float,
    x_prev: Sequence[float],
    x_splice: Sequence[float],
    end_xy: Sequence[float],
    *,
    zmp_splice: Sequence[float] | None = None,
    bump_time: float,
    end_time: float | None = None,
    g: float = GRAVITY,
) -> TrunkSolution:
    """The BVP (★) continued from a committed trunk (receding horizon, issue #14).

    ``t`` (N,) starts one sample before the splice: ``t[0] = t_{s-1}``, ``t[1] = t_s``; ``x_prev``,
    ``x_splice``: the committed trunk's x, y there.  Four conditions (plus two with ``end_time``)
    close the second-order BVP:

        x_0 = x_prev,   x_1 = x_splice,   x_{N-1} = end_xy   (and x_{N-1} = x_{N-2}: at rest)

    The two at the start fix the committed trunk's position AND discrete velocity at t_s.  As
    for the rest correction of :func:`solve_trunk` (module docstring), the missing degree of
    freedom is a correction of the reference, ``c_c β_c(t)`` with the sin² bump of
    :func:`continuation_bases` starting at t_s (zero with zero slope there, so the corrected ZMP is
    C¹ at the splice), and the end rest's ``c_e β_e``.  With ``zmp_splice`` (the committed plan's
    corrected ZMP at t_s) the difference to ``zmp_ref[1]`` is blended out with ρ_c over the bump
    window first, so the corrected reference equals the committed one at t_s (its rate may
    differ: a C⁰ reference, the trunk stays C¹).  Then (★) holds at
    row 1 with the committed ZMP and feet, so x_2 -- and with it the discrete velocity
    (:func:`heeltoe_model.finite_difference.first_difference`) and acceleration at t_s -- is the committed plan's as well: the
    concatenation satisfies (★) at every interior sample.  ``bump_time`` T_b [s]; the returned
    ``correction`` is the total reference correction (snap, bump, end), ``coefficients`` rows x,
    y of (c_c, c_e).
    """
    t = np.asarray(t, dtype=float)
    zmp_ref = np.asarray(zmp_ref, dtype=float)
    _check_continued(t, zmp_ref, trunk_mass, trunk_height, x_prev, x_splice, end_xy, bump_time, end_time)
    rest = end_time is not None
    m2, h = float(trunk_mass), float(trunk_height)
    D, G = _force_terms(t, feet, m2, g)
    beta, rho = continuation_bases(t, t[1], bump_time)
    ref, snap, be = _continued_reference(t, zmp_ref, rho, zmp_splice, end_xy, end_time)
    cols = np.column_stack([(D[:, None] * ref - G) / m2, D * beta / m2, D * be / m2])
    sol = _solve_bvp(t, h, g, cols, x_prev, end_xy)
    base, coeffs, correction = _fit_continued(sol, ref - zmp_ref, beta, be, x_splice, rest)
    return _trunk_solution(t, base, h, zmp_ref, correction, coeffs, snap, (0.0, 0.0, 0.0))


def _check_continued(
    t: np.ndarray, zmp_ref: np.ndarray, trunk_mass: float, trunk_height: float, x_prev: Sequence[float],
    x_splice: Sequence[float], end_xy: Sequence[float], bump_time: float, end_time: float | None,
) -> None:
    """The input checks of :func:`solve_trunk_continued` (raises PlanningError naming the value)."""
    _check_bvp("solve_trunk_continued", 5, t, zmp_ref, trunk_mass, trunk_height)
    if not (math.isfinite(bump_time) and bump_time > 0.0):
        raise PlanningError(f"bump_time = {bump_time} s must be > 0")
    for name, v in (("x_prev", x_prev), ("x_splice", x_splice), ("end_xy", end_xy)):
        if len(v) != 2 or not all(math.isfinite(float(c)) for c in v):
            raise PlanningError(f"{name} = {tuple(v)} must be two finite numbers")
    if end_time is not None and not (0.0 < float(end_time) < t[-1] - t[1] - bump_time + 1e-9):
        raise PlanningError(
            f"the continuation's bump ({bump_time} s) and end phase ({end_time} s) must fit after the splice "
            f"({t[-1] - t[1]:.3f} s of plan)"
        )


def _check_bvp(name: str, n_min: int, t: np.ndarray, zmp_ref: np.ndarray, trunk_mass: float, trunk_height: float) -> None:
    """The grid and mass checks of the BVP solvers (``name`` needs ``n_min`` samples or more;
    raises PlanningError naming the value)."""
    n = t.size
    if n < n_min or zmp_ref.shape != (n, 2):
        raise PlanningError(f"{name} needs N >= {n_min} samples and zmp (N, 2); got t {t.shape}, zmp {zmp_ref.shape}")
    if not np.all(np.diff(t) > 0.0):
        raise PlanningError(f"{name}: sample times must be strictly increasing")
    if not (trunk_mass > 0.0 and trunk_height > 0.0):
        raise PlanningError(f"trunk_mass = {trunk_mass} kg and trunk_height = {trunk_height} m must be > 0")


def _force_terms(t: np.ndarray, feet: Sequence[PointMass], m2: float, g: float) -> tuple[np.ndarray, np.ndarray]:
    """D (N,) and G (N, 2) of (★) on the grid ``t`` (N,): ``D = m2 g + Σ_f m_f (z̈_f + g)``,
    ``G = Σ_f m_f ((z̈_f + g) x_f - z_f ẍ_f)`` (eq. 2.3 with the trunk at constant height);
    raises PlanningError where D <= 0 (the feet accelerate down faster than gravity)."""
    n = t.size
    D = np.full(n, m2 * g)
    G = np.zeros((n, 2))
    for f in feet:
        fz = f.mass * (f.acc[:, 2] + g)
        D += fz
        G[:, 0] += fz * f.pos[:, 0] - f.mass * f.pos[:, 2] * f.acc[:, 0]
        G[:, 1] += fz * f.pos[:, 1] - f.mass * f.pos[:, 2] * f.acc[:, 1]
    if np.any(D <= 0.0):
        k = int(np.argmin(D))
        raise PlanningError(
            f"eq. (2.3): the three-mass vertical force Σ m_i (z̈_i + g) = {D[k]:.1f} N <= 0 at t = {t[k]:.3f} s "
            "(the feet accelerate down faster than gravity)"
        )
    return D, G


def _solve_bvp(
    t: np.ndarray, h: float, g: float, rhs: np.ndarray, first_xy: Sequence[float], last_xy: Sequence[float]
) -> np.ndarray:
    """The banded solves of (★): ``g x - h ẍ = rhs`` (N, K) at the interior samples, each column
    zero at both end rows except the trunk's x, y (columns 0, 1): ``first_xy`` at t[0] and
    ``last_xy`` at t[-1] (Dirichlet conditions).  ``rhs`` is overwritten at its end rows."""
    rhs[0, :] = 0.0
    rhs[-1, :] = 0.0
    rhs[0, 0:2] = first_xy
    rhs[-1, 0:2] = last_xy
    return solve_banded((1, 1), _operator(t, h, g), rhs)


def _trunk_solution(
    t: np.ndarray, base: np.ndarray, h: float, zmp_ref: np.ndarray, correction: np.ndarray, coeffs: np.ndarray,
    snap: np.ndarray, times: tuple[float, float, float],
) -> TrunkSolution:
    """The :class:`TrunkSolution` of the trunk's x, y ``base`` (N, 2) at the height h, with the
    discrete velocity and acceleration of the BVP (:func:`first_difference`, :func:`second_difference`)."""
    n = t.size
    pos = np.column_stack([base, np.full(n, h)])
    acc = np.column_stack([second_difference(t, base), np.zeros(n)])
    vel = np.column_stack([first_difference(t, base), np.zeros(n)])
    return TrunkSolution(t, pos, vel, acc, zmp_ref + correction, correction, coeffs, snap, *times)


def _continued_reference(
    t: np.ndarray, zmp_ref: np.ndarray, rho: np.ndarray, zmp_splice: Sequence[float] | None,
    end_xy: Sequence[float], end_time: float | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reference of :func:`solve_trunk_continued` before the bump: the splice snap blended out
    with ρ_c and (with ``end_time``) the end snap blended in; returns (ref (N, 2), snap (2, 2):
    rows splice and end, β_e (N,): the end rest's sin² bump, zero without ``end_time``)."""
    n = t.size
    snap_s = np.zeros(2) if zmp_splice is None else np.asarray(zmp_splice, float) - zmp_ref[1]
    ref = zmp_ref + rho[:, None] * snap_s[None, :]
    snap = np.zeros((2, 2))
    snap[0] = snap_s
    if end_time is not None:
        snap[1] = np.asarray(end_xy, float) - zmp_ref[-1]
        te = float(end_time)
        ue = (t - (t[-1] - te)) / te
        ref = ref + _smoothstep(ue)[:, None] * snap[1][None, :]
        be = np.where(ue >= 0.0, np.sin(np.pi * np.clip(ue, 0.0, 1.0)) ** 2, 0.0)
    else:
        be = np.zeros(n)
    return ref, snap, be


def _fit_continued(
    sol: np.ndarray, correction: np.ndarray, beta: np.ndarray, be: np.ndarray, x_splice: Sequence[float], rest: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(c_c, c_e) per axis of :func:`solve_trunk_continued` from the three banded solutions
    ``sol`` (N, 4: reference x, y, β_c, β_e): x_1 = x_splice and (``rest``) x_{N-1} = x_{N-2};
    returns (trunk x, y (N, 2), coefficients (2, 2), total reference correction (N, 2), updated
    in place from the snap correction ``correction``)."""
    base, Xc, Xe = sol[:, 0:2].copy(), sol[:, 2], sol[:, 3]
    coeffs = np.zeros((2, 2))
    target = np.asarray(x_splice, float)
    for ax in range(2):
        if rest:
            A = np.array([[Xc[1], Xe[1]], [Xc[-1] - Xc[-2], Xe[-1] - Xe[-2]]])
            b = np.array([target[ax] - base[1, ax], -(base[-1, ax] - base[-2, ax])])
            c = np.linalg.solve(A, b)
        else:
            c = np.array([(target[ax] - base[1, ax]) / Xc[1], 0.0])
        coeffs[ax] = c
        base[:, ax] += c[0] * Xc + c[1] * Xe
        correction[:, ax] += c[0] * beta + c[1] * be
    return base, coeffs, correction
