"""What the two transition systems (thesis 4.1, eq. 4.1-4.2) share: the result types, the
geometry, the bounded least-squares solve and the straight-leg check.

Geometry, in REP-103 terms (sagittal plane x forward, z up, pitch positive about +y, so a
POSITIVE foot pitch lifts the heel and a NEGATIVE one lifts the toe; joint pitch ``q = -θ`` of
the thesis).  Symbols: ``l_t, l_s`` thigh and shank, ``L = l_t + l_s``, ``l_f`` foot length,
``η`` heel-to-ankle ratio, toe arm ``t = (1-η) l_f`` and heel arm ``e = η l_f`` (edges measured
from the sole-frame origin under the ankle), ``a`` ankle height above the sole (0 in the
thesis), ``h`` hip (base_link) height, ``l_step`` the x distance between the two sole frames in
DS (the front foot lands flat ``l_step`` ahead of the rear foot).  A leg with absolute thigh
pitch ``α1 = q_hip`` and shank pitch ``α2 = q_hip + q_knee`` puts its ankle at
``(-l_t sin α1 - l_s sin α2, -l_t cos α1 - l_s cos α2)`` from the hip, and a point ``(ξ, -a)``
of a foot with pitch ``φ`` at ``ankle + (ξ cos φ - a sin φ, -ξ sin φ - a cos φ)`` -- eq. (2.5)-
(2.7) with ``θ = -q``.

:func:`heeltoe_planner.transition_equations.solve_toe_off` (eq. 4.1) and
:func:`~heeltoe_planner.transition_equations.solve_heel_strike` (eq. 4.2) each return a
:class:`TransitionConfig`; :func:`heeltoe_planner.transition.solve_transitions` pairs them.
The equations are solved with ``scipy.optimize.least_squares`` (analytic Jacobian, the knee
bounded to the bent branch, :func:`solve_least_squares`) to a residual far below the thesis' 1 mm
IPOPT tolerance (6.3); a solution with a residual above :data:`RESIDUAL_TOL` is "no solution".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import InfeasibleGaitError

RESIDUAL_TOL = 1e-9  # [m] a solution with a larger residual is "no solution"
KNEE_MAX = math.pi - 1e-3  # [rad] the knee stays on the bent (q_knee > 0) branch


@dataclass(frozen=True)
class LegPose:
    """Sagittal joint angles of one leg (REP-103 signs) [rad]."""

    hip_pitch: float
    knee: float
    ankle_pitch: float

    def as_array(self) -> np.ndarray:
        return np.array([self.hip_pitch, self.knee, self.ankle_pitch])


@dataclass(frozen=True)
class TransitionConfig:
    """One transition configuration (toe-off or heel strike).

    ``front``/``rear``: the legs' joint angles; ``hip_x``: x of the hip relative to the REAR
    sole frame [m] (hip at height ``trunk_height``); ``pitch``/``height``: pitch [rad] and z [m]
    of the rotating foot's sole frame (rear foot at toe-off, front foot at heel strike);
    ``residual``: the equations' residuals [m] at the solution; ``unknowns``: the solver's
    unknowns (see the module docstring).
    """

    name: str
    equation: str
    front: LegPose
    rear: LegPose
    hip_x: float
    pitch: float
    height: float
    residual: np.ndarray
    unknowns: np.ndarray
    nfev: int
    limited: bool = False  # pitch limited below eq. (4.1)'s solution (see solve_transitions)

    @property
    def max_residual(self) -> float:
        return float(np.max(np.abs(self.residual)))


def solve_least_squares(
    fun: Callable[..., np.ndarray],
    jac: Callable[..., np.ndarray],
    guesses: Sequence[Sequence[float]],
    lower: np.ndarray,
    upper: np.ndarray,
    args: tuple[Any, ...],
) -> Any:
    """``least_squares`` (trf, analytic ``jac``, ``bounds=(lower, upper)``) from each of the
    ``guesses`` in turn until one reaches :data:`RESIDUAL_TOL`; the result with the smallest
    largest residual."""
    best = None
    for x0 in guesses:
        x0 = np.clip(np.asarray(x0, dtype=float), lower + 1e-9, upper - 1e-9)
        res = least_squares(
            fun, x0, jac=jac, bounds=(lower, upper), args=args, method="trf", xtol=1e-15, ftol=1e-15, gtol=1e-15,
            max_nfev=200,
        )
        r = float(np.max(np.abs(res.fun)))
        if best is None or r < best[0]:
            best = (r, res)
        if r < RESIDUAL_TOL:
            break
    assert best is not None
    return best[1]


def fmt(x: float) -> str:
    """A length or angle in an error message (4 significant digits)."""
    return f"{x:.4g}"


def straight_leg_angle(robot: RobotParams, step_length: float, trunk_height: float) -> float:
    """The straight leg's angle from the vertical, acos((h - a) / (l_t + l_s)) [rad] (eq. 4.1 /
    4.2 third line), after the checks both systems share (finite inputs, a hip the straight leg
    can reach and above the ankle); raises :class:`InfeasibleGaitError` naming the limit."""
    L, a, h = robot.leg_length, robot.ankle_height, trunk_height
    if not (math.isfinite(step_length) and math.isfinite(trunk_height)):
        raise InfeasibleGaitError(
            f"eq. (4.1)-(4.2): step_length = {step_length}, trunk_height = {trunk_height} must be finite"
        )
    if h - a > L:
        raise InfeasibleGaitError(
            f"eq. (4.1) third line (l_t + l_s) cos(β) = h - a: trunk_height = {fmt(h)} m is higher than a "
            f"straight leg reaches (l_t + l_s + ankle_height = {fmt(L + a)} m)"
        )
    if h - a <= 0.0:
        raise InfeasibleGaitError(
            f"eq. (4.1)-(4.2): trunk_height = {fmt(h)} m must exceed ankle_height = {fmt(a)} m"
        )
    return math.acos((h - a) / L)
