"""Transition model (thesis 4.1, eq. 4.1-4.2): residuals, and the geometry checked independently
with the URDF's Pinocchio forward kinematics and with eq. (2.5)-(2.7) (thesis_sagittal_fk)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import load_robot, thesis_sagittal_fk
from heeltoe_model.walk_params import InfeasibleGaitError
from heeltoe_planner.transition import solve_transitions
from heeltoe_planner.transition_common import TransitionConfig
from heeltoe_planner.transition_equations import toe_off_residual

ROBOT = load_robot()
KIN = RobotKinematics(ROBOT)
UPRIGHT = np.array([0.0, 0.0, 0.0, 1.0])
GEOM_TOL = 1e-9  # [m]


def _pitch(R: np.ndarray) -> float:
    return math.atan2(R[0, 2], R[0, 0])


def _pose(config: TransitionConfig, h: float, rear: str = "l_") -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Pinocchio FK of a transition configuration: rear sole frame at x = 0, hip at (hip_x, h)."""
    front = "r_" if rear == "l_" else "l_"
    q = np.zeros(12)
    for side, leg in ((rear, config.rear), (front, config.front)):
        off = 0 if side == "l_" else 6
        q[off + 2 : off + 5] = leg.as_array()
    return KIN.frame_poses(np.array([config.hip_x, 0.0, h]), UPRIGHT, q)


def _check_toe_off(sol, l_step: float, h: float) -> None:  # type: ignore[no-untyped-def]
    f = _pose(sol.toe_off, h)
    # front leg straight, foot flat, its sole frame l_step ahead of the rear one
    assert sol.toe_off.front.knee == 0.0
    assert abs(f["r_sole"][1][0] - l_step) < GEOM_TOL and abs(f["r_sole"][1][2]) < GEOM_TOL
    assert abs(f["r_toe"][1][2]) < GEOM_TOL and abs(f["r_heel"][1][2]) < GEOM_TOL
    # rear foot on its toe edge, which stays where it was when the foot was flat at x = 0
    assert abs(f["l_toe"][1][2]) < GEOM_TOL
    assert abs(f["l_toe"][1][0] - ROBOT.toe_offset) < GEOM_TOL
    assert f["l_heel"][1][2] > 0.0  # heel up
    assert abs(_pitch(f["l_sole"][0]) - sol.theta_i) < GEOM_TOL
    assert abs(f["l_sole"][1][2] - sol.z_i) < GEOM_TOL


def _check_heel_strike(sol, l_step: float, h: float) -> None:  # type: ignore[no-untyped-def]
    f = _pose(sol.heel_strike, h)
    # rear leg straight, foot flat at x = 0
    assert sol.heel_strike.rear.knee == 0.0
    assert abs(f["l_sole"][1][0]) < GEOM_TOL and abs(f["l_toe"][1][2]) < GEOM_TOL and abs(f["l_heel"][1][2]) < GEOM_TOL
    # front foot on its heel edge, where the heel of the flat foot at l_step will be; toe up
    assert abs(f["r_heel"][1][2]) < GEOM_TOL
    assert abs(f["r_heel"][1][0] - (l_step + ROBOT.heel_offset)) < GEOM_TOL
    assert f["r_toe"][1][2] > 0.0
    assert abs(_pitch(f["r_sole"][0]) - sol.theta_e) < GEOM_TOL
    # the last line of eq. (4.2): the front foot lands at the toe-off height z_i
    assert abs(f["r_sole"][1][2] - sol.z_i) < GEOM_TOL
    assert abs(sol.z_e - sol.z_i) < GEOM_TOL


def test_table_7_1_residuals_below_1e_6():
    """The table 7.1 transitions (l_step 0.6 m, h 0.55 m) solve eq. (4.1) and (4.2) to < 1e-6 m."""
    sol = solve_transitions(ROBOT, 0.6, 0.55)
    assert sol.max_residual < 1e-6
    assert np.max(np.abs(sol.toe_off.residual)) < 1e-6 and np.max(np.abs(sol.heel_strike.residual)) < 1e-6


def test_table_7_1_toe_off_geometry_pinocchio():
    """Toe-off: front leg straight and flat, rear foot's toe edge on the ground at its flat position (Pinocchio FK)."""
    _check_toe_off(solve_transitions(ROBOT, 0.6, 0.55), 0.6, 0.55)


def test_table_7_1_heel_strike_geometry_pinocchio():
    """Heel strike: rear leg straight and flat, front heel edge on the ground at l_step - η l_f, toe up (Pinocchio FK)."""
    _check_heel_strike(solve_transitions(ROBOT, 0.6, 0.55), 0.6, 0.55)


def test_toe_off_matches_thesis_fk_eq_2_5():
    """The toe-off configuration satisfies eq. (2.5)/(2.7) of the thesis (θ = -q): toe and centre of foot heights."""
    sol = solve_transitions(ROBOT, 0.6, 0.55)
    rear, front = sol.toe_off.rear, sol.toe_off.front
    r = thesis_sagittal_fk(ROBOT, -rear.hip_pitch, -rear.knee, -rear.ankle_pitch, +1)
    f = thesis_sagittal_fk(ROBOT, -front.hip_pitch, -front.knee, -front.ankle_pitch, -1)
    h = 0.55
    assert abs(r["toe"][2] + h) < GEOM_TOL  # toe on the ground (z = -h below the hip)
    assert abs(f["cof"][2] + h) < GEOM_TOL and abs(f["toe"][2] + h) < GEOM_TOL
    assert abs((f["cof"][0] - r["toe"][0]) - (0.6 - ROBOT.toe_offset)) < GEOM_TOL


def test_rear_ankle_at_right_angle_in_eq_4_1():
    """Eq. (4.1) keeps the rear ankle at a right angle (joint 0): the foot pitch is the shank pitch."""
    sol = solve_transitions(ROBOT, 0.6, 0.55)
    assert sol.toe_off.rear.ankle_pitch == 0.0
    assert abs(sol.theta_i - (sol.toe_off.rear.hip_pitch + sol.toe_off.rear.knee)) < 1e-12


def test_toe_off_root_agrees_with_an_independent_scan():
    """The bent-knee root of eq. (4.1) equals the one found by bisection on the one-dimensional reduction."""
    lt, ls, t, L, h, l_step = 0.35, 0.35, ROBOT.toe_offset, ROBOT.leg_length, 0.55, 0.6
    beta = math.acos(h / L)
    tx, tz = t - l_step + L * math.sin(beta), -h

    def f(phi: float) -> float:  # |knee - hip| - l_t for the ankle at a right angle, pitch phi
        ax, az = tx - t * math.cos(phi), tz + t * math.sin(phi)
        return math.hypot(ax + ls * math.sin(phi), az + ls * math.cos(phi)) - lt

    grid = np.linspace(0.01, 1.5, 2000)
    vals = np.array([f(p) for p in grid])
    i = int(np.flatnonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[-1])
    lo, hi = grid[i], grid[i + 1]
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if np.sign(f(mid)) == np.sign(f(lo)) else (lo, mid)
    sol = solve_transitions(ROBOT, l_step, h)
    assert abs(sol.theta_i - 0.5 * (lo + hi)) < 1e-9
    assert sol.toe_off.rear.knee > 0.0


def test_pitch_limit_keeps_the_toe_on_the_ground():
    """With max_pitch the rear foot pitches by max_pitch on its toe edge and eq. (4.2) lands at the new z_i."""
    sol = solve_transitions(ROBOT, 0.6, 0.55, max_pitch=0.6)
    assert sol.limited and sol.toe_off_thesis is not None and sol.toe_off_thesis.pitch > 0.6
    assert abs(sol.theta_i - 0.6) < 1e-12
    assert sol.max_residual < 1e-9
    _check_toe_off(sol, 0.6, 0.55)
    _check_heel_strike(sol, 0.6, 0.55)


def test_unlimited_when_below_the_cap():
    """A cap above eq. (4.1)'s pitch changes nothing."""
    a = solve_transitions(ROBOT, 0.6, 0.55)
    b = solve_transitions(ROBOT, 0.6, 0.55, max_pitch=1.5)
    assert not b.limited and b.theta_i == a.theta_i and b.theta_e == a.theta_e


def test_residual_function_is_zero_at_solution_and_not_elsewhere():
    """The residual of eq. (4.1) vanishes at the solution and not at a perturbed point (the test can fail)."""
    sol = solve_transitions(ROBOT, 0.6, 0.55)
    v = sol.toe_off.unknowns
    assert np.max(np.abs(toe_off_residual(v, ROBOT, 0.6, 0.55))) < 1e-12
    assert np.max(np.abs(toe_off_residual(v + np.array([0.01, 0.0, 0.0]), ROBOT, 0.6, 0.55))) > 1e-3


@pytest.mark.parametrize(
    ("l_step", "h", "words"),
    [
        (1.2, 0.55, ["eq. (4.1)", "step_length = 1.2", "trunk_height = 0.55", "step too long"]),
        (0.05, 0.55, ["eq. (4.1)", "step_length = 0.05", "step too short"]),
        (0.10, 0.55, ["eq. (4.1)", "heel-DOWN", "step too short"]),
        (0.6, 0.75, ["eq. (4.1)", "trunk_height = 0.75", "straight leg reaches"]),
    ],
)
def test_infeasible_sets_raise_with_reason(l_step: float, h: float, words: list[str]):
    """An infeasible (step_length, trunk_height) raises InfeasibleGaitError naming the equation, values and why."""
    with pytest.raises(InfeasibleGaitError) as err:
        solve_transitions(ROBOT, l_step, h)
    for w in words:
        assert w in str(err.value)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(l_step=st.floats(0.15, 1.1), h=st.floats(0.42, 0.69))
def test_random_sets_solve_or_raise(l_step: float, h: float):
    """For any (l_step, h) the solver either meets eq. (4.1)-(4.2) to 1e-9 m with the stated geometry, or raises."""
    try:
        sol = solve_transitions(ROBOT, l_step, h)
    except InfeasibleGaitError as err:
        assert "eq. (4." in str(err) and f"{h:.4g}" in str(err)
        return
    assert sol.max_residual < 1e-9
    assert sol.theta_i > 0.0 > sol.theta_e
    _check_toe_off(sol, l_step, h)
    _check_heel_strike(sol, l_step, h)


def test_solutions_are_kept_and_equal_a_fresh_solve():
    """solve_transitions keeps its solutions: the same arguments give the same (frozen) object,
    equal to a solve after clear_transition_cache; an infeasible set still raises every time."""
    from heeltoe_planner.transition import clear_transition_cache

    a = solve_transitions(ROBOT, 0.55, 0.55, 0.6)
    assert solve_transitions(ROBOT, 0.55, 0.55, 0.6) is a
    clear_transition_cache()
    b = solve_transitions(ROBOT, 0.55, 0.55, 0.6)
    assert b is not a
    assert (b.theta_i, b.theta_e, b.z_i) == (a.theta_i, a.theta_e, a.z_i)
    assert np.array_equal(b.toe_off.unknowns, a.toe_off.unknowns)
    assert solve_transitions(ROBOT, 0.55, 0.55, None) is not a  # the pitch limit is part of the key
    for _ in range(2):
        with pytest.raises(InfeasibleGaitError, match="step too long"):
            solve_transitions(ROBOT, 1.2, 0.55)
    with pytest.raises(InfeasibleGaitError):
        solve_transitions(ROBOT, float("nan"), 0.55)
