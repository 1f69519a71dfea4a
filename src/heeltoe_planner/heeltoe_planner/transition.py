"""Transition model (thesis 4.1, eq. 4.1-4.2): the toe-off and heel-strike configurations.

The transition model fixes how the feet are posed at the two ends of a double-support phase
(DS).  What the planner takes from it are four numbers, per step length and trunk height:

* ``theta_i``, ``z_i`` -- pitch [rad] and height [m] of the REAR foot's sole frame at the END of
  DS (toe-off, "From Double Support to Single Support", 4.1.2, fig. 4.1 b, eq. 4.1);
* ``theta_e``, ``z_e`` -- pitch and height of the FRONT foot's sole frame at the START of DS
  (heel strike, "From Single Support to Double Support", 4.1.3, fig. 4.1 a, eq. 4.2).

In DS the rear foot rotates about its toe edge from flat to ``theta_i`` and the front foot about
its heel edge from ``theta_e`` to flat (eq. 4.8); in single support the swing foot goes from the
toe-off pose to the next heel-strike pose (:mod:`heeltoe_planner.swing`).

The two configurations, eq. (4.1) and (4.2) with the fixes to the thesis' equations and what
they give at table 7.1: :mod:`heeltoe_planner.transition_equations`; the geometry, the result
types and the solver they share: :mod:`heeltoe_planner.transition_common`.
:func:`solve_transitions` solves both for one step length and trunk height (toe-off first: the
heel strike needs its z_i) and keeps the solutions.

Note: the legs are straight only in these reference configurations.  The trunk itself is
planned from the ZMP (:mod:`heeltoe_planner.three_mass`), so in the plan the legs bend at the
transitions; with the thesis' ``h < l_t + l_s`` the straight-leg poses would even have the hip
move backwards during DS.  The transition model supplies the feet's pitch and height only.

The equations are solved with ``scipy.optimize.least_squares`` (analytic Jacobian, the knee
bounded to the bent branch) to a residual far below the thesis' 1 mm IPOPT tolerance (6.3);
the residuals are part of the result.  A parameter set with no solution raises
:class:`~heeltoe_model.walk_params.InfeasibleGaitError` naming the equation, the parameters and
the geometric reason.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import InfeasibleGaitError
from heeltoe_planner.transition_common import TransitionConfig
from heeltoe_planner.transition_equations import limit_toe_off, solve_heel_strike, solve_toe_off


@dataclass(frozen=True)
class TransitionSolution:
    """Both transition configurations for one (step_length, trunk_height) [eq. 4.1-4.2]."""

    step_length: float  # l_step [m]
    trunk_height: float  # h [m]
    toe_off: TransitionConfig  # eq. (4.1), possibly pitch limited (what the plan uses)
    heel_strike: TransitionConfig  # eq. (4.2) with the toe_off's z_i
    toe_off_thesis: TransitionConfig | None = None  # eq. (4.1) without the pitch limit

    @property
    def limited(self) -> bool:
        """True if the toe-off pitch was limited below eq. (4.1)'s."""
        return self.toe_off.limited

    @property
    def theta_i(self) -> float:
        """Toe-off pitch of the rear foot [rad] (> 0: heel up)."""
        return self.toe_off.pitch

    @property
    def z_i(self) -> float:
        """Toe-off height of the rear foot's sole frame [m]."""
        return self.toe_off.height

    @property
    def theta_e(self) -> float:
        """Heel-strike pitch of the front foot [rad] (< 0: toe up)."""
        return self.heel_strike.pitch

    @property
    def z_e(self) -> float:
        """Heel-strike height of the front foot's sole frame [m] (= z_i, eq. 4.2 last line)."""
        return self.heel_strike.height

    @property
    def max_residual(self) -> float:
        """Largest absolute residual of eq. (4.1) and (4.2) [m]."""
        return max(self.toe_off.max_residual, self.heel_strike.max_residual)

    def summary(self) -> dict[str, float]:
        thesis = self.toe_off_thesis or self.toe_off
        return {
            "theta_i_thesis_rad": thesis.pitch,
            "pitch_limited": float(self.limited),
            "theta_i_rad": self.theta_i,
            "z_i_m": self.z_i,
            "theta_e_rad": self.theta_e,
            "z_e_m": self.z_e,
            "max_residual_m": self.max_residual,
        }


_MEMO: dict[tuple[str, float, float, float | None], TransitionSolution] = {}
_MEMO_LOCK = threading.Lock()  # the node plans on its worker thread and its executor
MEMO_SIZE = 256  # solutions kept by solve_transitions (oldest dropped first)


def clear_transition_cache() -> None:
    """Forget the solutions :func:`solve_transitions` keeps (for timing a cold plan)."""
    with _MEMO_LOCK:
        _MEMO.clear()


def solve_transitions(
    robot: RobotParams, step_length: float, trunk_height: float, max_pitch: float | None = None
) -> TransitionSolution:
    """Toe-off (eq. 4.1) then heel strike (eq. 4.2, which needs z_i) for one step length and trunk height.

    The solution depends on nothing else, so the last :data:`MEMO_SIZE` solutions are kept and
    returned again for the same arguments (the same object: it is frozen; a re-plan with the
    same step length, and every online update, solves the two least-squares problems once).

    ``max_pitch`` [rad] (None: no limit) caps the toe-off pitch the planner uses: when eq.
    (4.1)'s θ_i exceeds it, the toe-off configuration keeps the toe on the ground but pitches
    the rear foot by ``max_pitch`` only (its ankle then is not at the right angle), z_i follows
    (``t sin θ``) and eq. (4.2) is solved with that z_i.  The unlimited solution of (4.1)
    stays available as ``TransitionSolution.toe_off_thesis``.

    Raises :class:`InfeasibleGaitError` if either system has no solution (residual above
    :data:`RESIDUAL_TOL`) or if the toe-off foot would be heel-down (step too short for the
    trunk height).  The reference configurations are not checked against the joint limits:
    the planned trunk is not where the straight-leg configurations put it, the plan's IK is.
    """
    key = (repr(robot), float(step_length), float(trunk_height), None if max_pitch is None else float(max_pitch))
    with _MEMO_LOCK:
        hit = _MEMO.get(key)
    if hit is not None:
        return hit
    sol = _solve_transitions(robot, step_length, trunk_height, max_pitch)
    with _MEMO_LOCK:
        while len(_MEMO) >= MEMO_SIZE:
            _MEMO.pop(next(iter(_MEMO)), None)
        _MEMO[key] = sol
    return sol


def _solve_transitions(
    robot: RobotParams, step_length: float, trunk_height: float, max_pitch: float | None
) -> TransitionSolution:
    toe = solve_toe_off(robot, step_length, trunk_height)
    thesis = toe
    if max_pitch is not None:
        if not (math.isfinite(max_pitch) and 0.0 < max_pitch < math.pi / 2):
            raise InfeasibleGaitError(f"max_pitch = {max_pitch} rad must lie in (0, π/2)")
        if toe.pitch > max_pitch:
            toe = limit_toe_off(robot, toe, step_length, trunk_height, max_pitch)
    heel = solve_heel_strike(robot, step_length, trunk_height, toe.height)
    return TransitionSolution(step_length, trunk_height, toe, heel, thesis)

