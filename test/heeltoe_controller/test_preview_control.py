"""Preview control core (thesis eq. 5.3-5.20): output model, Riccati two ways, gains, the law."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heeltoe_controller.preview_control import (
    PreviewControlError,
    PreviewLaw,
    cart_matrices,
    error_system,
    gain_synthesis,
    output_row,
    solve_riccati_dare,
    solve_riccati_eigen,
    symplectic_matrix,
    three_mass_zmp,
)
from heeltoe_model.robot import GRAVITY


def _problem(robot, dt: float, h: float, q: float, r: float):
    d = output_row(robot, h)
    A, B = cart_matrices(dt)
    Phi, Gamma = error_system(A, B, d)
    Q = np.zeros((4, 4))
    Q[0, 0] = q
    return Phi, Gamma, Q, np.array([[r]])


def _dare_residual(P, Phi, Gamma, Q, R) -> float:
    S = R + Gamma.T @ P @ Gamma
    rhs = Phi.T @ P @ Phi - Phi.T @ P @ Gamma @ np.linalg.solve(S, Gamma.T @ P @ Phi) + Q
    return float(np.abs(rhs - P).max() / np.abs(P).max())


@settings(max_examples=40, deadline=None)
@given(
    rate=st.floats(50.0, 250.0),
    h=st.floats(0.3, 1.0),
    log_ratio=st.floats(4.0, 9.0),
)
def test_eigenvector_riccati_agrees_with_dare(robot, rate, h, log_ratio):
    """The thesis' eigenvector solution (5.19-5.20, |μ| > 1 of O) equals scipy's DARE within
    1e-8 relative over 50-250 Hz, h 0.3-1 m, Q/R 1e4-1e9."""
    Phi, Gamma, Q, R = _problem(robot, 1.0 / rate, h, 1.0, 10.0**-log_ratio)
    P_dare = solve_riccati_dare(Phi, Gamma, Q, R)
    P_eig = solve_riccati_eigen(Phi, Gamma, Q, R)
    assert np.abs(P_eig - P_dare).max() <= 1e-8 * np.abs(P_dare).max()


def test_eigenvector_method_degrades_gracefully_at_high_rates(robot):
    """At 1 kHz the eigenvector method still agrees with DARE within 1e-5 (its eigenvectors
    are ill-conditioned there: the pair e^{±ωΔt} straddles the unit circle), and DARE itself
    still satisfies its equation to 1e-10."""
    Phi, Gamma, Q, R = _problem(robot, 1e-3, 0.55, 1.0, 1e-6)
    P_dare = solve_riccati_dare(Phi, Gamma, Q, R)
    P_eig = solve_riccati_eigen(Phi, Gamma, Q, R)
    assert _dare_residual(P_dare, Phi, Gamma, Q, R) < 1e-10
    assert np.abs(P_eig - P_dare).max() <= 1e-5 * np.abs(P_dare).max()


def test_dare_solution_satisfies_the_riccati_equation(robot):
    """P from solve_discrete_are satisfies eq. (5.18) at the fixed point to 1e-10 relative."""
    Phi, Gamma, Q, R = _problem(robot, 0.005, 0.55, 1.0, 1e-6)
    P = solve_riccati_dare(Phi, Gamma, Q, R)
    assert _dare_residual(P, Phi, Gamma, Q, R) < 1e-10
    assert np.all(np.linalg.eigvalsh(P) > -1e-9 * np.abs(P).max())


def test_stable_eigenvectors_of_O_give_the_antistabilising_solution(robot):
    """Reading (5.20) with the stable eigenvalues of O (the backward map) yields a negative
    definite P whose gain destabilises the loop -- the typo the module docstring derives."""
    Phi, Gamma, Q, R = _problem(robot, 0.005, 0.55, 1.0, 1e-6)
    P_bad = solve_riccati_eigen(Phi, Gamma, Q, R, take="stable")
    assert np.max(np.linalg.eigvalsh(P_bad)) < 0.0
    K = np.linalg.solve(R + Gamma.T @ P_bad @ Gamma, Gamma.T @ P_bad @ Phi)
    assert np.max(np.abs(np.linalg.eigvals(Phi - Gamma @ K))) > 1.0


def test_O_maps_the_optimal_trajectory_backwards(robot):
    """On the optimal closed loop, [x̃[k]; P x̃[k]] = O [x̃[k+1]; P x̃[k+1]] (the derivation of
    eq. 5.19), for a random state."""
    Phi, Gamma, Q, R = _problem(robot, 0.005, 0.55, 1.0, 1e-6)
    P = solve_riccati_dare(Phi, Gamma, Q, R)
    K = np.linalg.solve(R + Gamma.T @ P @ Gamma, Gamma.T @ P @ Phi)
    x0 = np.random.default_rng(3).normal(size=4)
    x1 = (Phi - Gamma @ K) @ x0
    lhs = np.concatenate([x0, P @ x0])
    rhs = symplectic_matrix(Phi, Gamma, Q, R) @ np.concatenate([x1, P @ x1])
    assert np.allclose(lhs, rhs, rtol=1e-7, atol=1e-9 * np.abs(lhs).max())


@settings(max_examples=30, deadline=None)
@given(rate=st.floats(20.0, 1000.0), h=st.floats(0.2, 1.5), q=st.floats(1e-3, 1e3), log_r=st.floats(-10.0, -2.0))
def test_closed_loop_is_stable(robot, rate, h, q, log_r):
    """Spectral radius of Φ - Γ K is < 1 for any rate, height and positive weights."""
    g = gain_synthesis(1.0 / rate, 10, output_row(robot, h), q, 10.0**log_r)
    assert np.max(np.abs(np.linalg.eigvals(g.closed_loop))) < 1.0


def test_first_preview_gain_equals_the_integral_gain(robot):
    """G[1] = K_s (eq. 5.17 with Φ Ĩ = Ĩ)."""
    g = gain_synthesis(0.005, 320, output_row(robot, 0.55), 1.0, 1e-6)
    assert g.G[0] == pytest.approx(g.K_s, rel=1e-12)


def test_preview_gains_decay_over_the_horizon(robot):
    """The preview gains of the default design decay: |G[N]| < 1e-2 |G[1]| at 1.6 s, and the
    envelope keeps shrinking over the second half of the horizon."""
    g = gain_synthesis(0.005, 320, output_row(robot, 0.55), 1.0, 1e-6)
    assert abs(g.G[-1]) < 1e-2 * abs(g.G[0])
    assert np.max(np.abs(g.G[240:])) < np.max(np.abs(g.G[160:240]))
    assert g.preview_steps == 320


def test_gain_synthesis_methods_give_the_same_gains(robot):
    """K and G from the eigenvector method equal the DARE ones to 1e-7 relative (200 Hz)."""
    d = output_row(robot, 0.55)
    a = gain_synthesis(0.005, 320, d, 1.0, 1e-6, method="dare")
    b = gain_synthesis(0.005, 320, d, 1.0, 1e-6, method="eigen")
    assert np.allclose(b.K, a.K, rtol=1e-7)
    assert np.allclose(b.G, a.G, rtol=1e-6, atol=1e-7 * abs(a.G[0]))


def _track(law: PreviewLaw, d: np.ndarray, r: np.ndarray, n_prev: int) -> np.ndarray:
    """Closed loop of the cart model with the law; returns the output y = D X (K,)."""
    pad = np.concatenate([r, np.repeat(r[-1:], n_prev + 1)])
    dr = np.diff(pad, prepend=pad[:1])
    y = np.empty(r.size)
    for k in range(r.size):
        yk = d @ law.X[:, 0]
        y[k] = yk
        window = np.repeat(dr[k + 1 : k + 1 + n_prev, None], 2, axis=1)
        law.step(np.array([yk - r[k]] * 2), window)
    return y


def test_step_response_converges_without_steady_state_error(robot):
    """A 0.1 m step of the reference at t = 2 s is tracked with zero steady-state error
    (< 1e-6 m after 3 s), and the preview makes the output move before the step."""
    dt, n_prev = 0.005, 320
    d = output_row(robot, 0.55)
    law = PreviewLaw(gain_synthesis(dt, n_prev, d, 1.0, 1e-6))
    k_step = 400
    r = np.zeros(1000)
    r[k_step:] = 0.1
    y = _track(law, d, r, n_prev)
    assert abs(y[-1] - 0.1) < 1e-6
    assert np.max(np.abs(y[-200:] - 0.1)) < 1e-6
    assert abs(y[k_step - 20]) > 1e-4  # anticipation (the non-minimum-phase dip)


def test_longer_preview_tracks_a_step_better(robot):
    """The squared tracking error of a step shrinks from a 0.1 s to a 1.6 s preview."""
    dt = 0.005
    d = output_row(robot, 0.55)
    r = np.zeros(1000)
    r[400:] = 0.1
    cost = []
    for n_prev in (20, 320):
        law = PreviewLaw(gain_synthesis(dt, n_prev, d, 1.0, 1e-6))
        y = _track(law, d, r, n_prev)
        cost.append(float(np.sum((y - r) ** 2)))
    assert cost[1] < 0.5 * cost[0]


def test_incremental_law_equals_the_absolute_form_when_the_reference_starts_still(robot):
    """From rest with r = 0 over the first N samples, the incremental law produces the same jerk
    as eq. (5.16)'s absolute form u = -K_s Σe - K_x X + Σ G r[k+j]; with a reference moving at
    once the absolute form differs by the constant -Σ G[j] r[j-1]."""
    dt, n = 0.005, 100
    d = output_row(robot, 0.55)
    g = gain_synthesis(dt, n, d, 1.0, 1e-6)
    for delay, expect_equal in ((150, True), (0, False)):
        r = np.zeros(400)
        r[delay:] = 0.05 * np.minimum(1.0, np.arange(400 - delay) / 50.0)
        pad = np.concatenate([r, np.repeat(r[-1:], n + 1)])
        dr = np.diff(pad, prepend=pad[:1])
        law = PreviewLaw(g)
        X = np.zeros(3)
        s = 0.0
        diffs = []
        for k in range(300):
            e = d @ law.X[:, 0] - r[k]
            u_inc = law.step(np.array([e, e]), np.repeat(dr[k + 1 : k + 1 + n, None], 2, axis=1))[0]
            s += d @ X - r[k]
            u_abs = -g.K_s * s - g.K_x @ X + g.G @ pad[k + 1 : k + 1 + n]
            X = g.A @ X + g.B * u_abs
            diffs.append(abs(u_inc - u_abs))
        if expect_equal:
            assert max(diffs) < 1e-6 * max(1.0, np.max(np.abs(g.G @ pad[1 : 1 + n])))
        else:
            assert diffs[0] > 1.0  # [m/s³]


def test_gain_swap_with_a_new_period_keeps_the_physical_state(robot):
    """Changing Δt mid-run keeps X and u, and re-derives X[k-1] so that A X[k-1] + B u = X."""
    d = output_row(robot, 0.55)
    law = PreviewLaw(gain_synthesis(0.005, 50, d, 1.0, 1e-6))
    rng = np.random.default_rng(1)
    for _ in range(20):
        law.step(rng.normal(size=2) * 1e-3, np.zeros((50, 2)))
    X, u = law.X.copy(), law.u.copy()
    g2 = gain_synthesis(0.0025, 100, d, 1.0, 1e-6)
    law.set_gains(g2)
    assert np.array_equal(law.X, X) and np.array_equal(law.u, u)
    assert np.allclose(g2.A @ law.X_prev + np.outer(g2.B, law.u), X, atol=1e-12)


def test_output_row_predicts_the_three_mass_response_to_a_trunk_correction(robot):
    """With the feet fixed in odom, shifting the trunk by δ and accelerating it by δ̈ moves the
    three-mass ZMP (eq. 2.3) by exactly D [δ, 0, δ̈]; the thesis' D (feet follow the trunk)
    over-predicts by M / m_base."""
    h = 0.55
    d = output_row(robot, h)
    p_t, a_t = np.array([0.1, 0.02, h]), np.array([0.3, -0.2, 0.0])
    p_f = np.array([[0.3, 0.115, 0.0], [-0.1, -0.115, 0.03]])
    a_f = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    base = three_mass_zmp(robot.trunk_mass, robot.leg_mass, p_t, a_t, p_f, a_f)
    delta, delta_acc = np.array([0.02, -0.01, 0.0]), np.array([0.5, 0.25, 0.0])
    moved = three_mass_zmp(robot.trunk_mass, robot.leg_mass, p_t + delta, a_t + delta_acc, p_f, a_f)
    pred = d[0] * delta[:2] + d[2] * delta_acc[:2]
    assert np.allclose(moved - base, pred, atol=1e-12)
    thesis = output_row(robot, h, feet_follow_trunk=True)
    assert thesis[0] / d[0] == pytest.approx(robot.total_mass / robot.trunk_mass)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_three_mass_zmp_is_translation_invariant_and_matches_the_planner(robot, seed):
    """Shifting every mass by v shifts eq. (2.3)'s ZMP by v_xy, and the result equals the
    planner's multi_mass_zmp for the same masses."""
    from heeltoe_planner.three_mass import PointMass, multi_mass_zmp

    rng = np.random.default_rng(seed)
    p_t = rng.normal(size=(5, 3)) * 0.3 + [0, 0, 0.55]
    a_t = rng.normal(size=(5, 3))
    p_f = rng.normal(size=(5, 2, 3)) * 0.3
    p_f[..., 2] = np.abs(p_f[..., 2]) * 0.1
    a_f = rng.normal(size=(5, 2, 3)) * 3.0
    z = three_mass_zmp(robot.trunk_mass, robot.leg_mass, p_t, a_t, p_f, a_f)
    v = np.array([1.7, -0.4, 0.0])
    z2 = three_mass_zmp(robot.trunk_mass, robot.leg_mass, p_t + v, a_t, p_f + v, a_f)
    assert np.allclose(z2 - z, v[:2], atol=1e-12)
    ref = multi_mass_zmp(
        [
            PointMass(robot.trunk_mass, p_t, a_t),
            PointMass(robot.leg_mass, p_f[:, 0], a_f[:, 0]),
            PointMass(robot.leg_mass, p_f[:, 1], a_f[:, 1]),
        ],
        GRAVITY,
    )
    assert np.allclose(z, ref, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(zmp_weight=0.0), "zmp_weight"),
        (dict(jerk_weight=-1.0), "jerk_weight"),
        (dict(preview_steps=0), "preview_steps"),
        (dict(dt=0.0), "dt"),
        (dict(method="schur"), "method"),
    ],
)
def test_gain_synthesis_refuses_bad_inputs_by_name(robot, kwargs, word):
    """Bad synthesis inputs raise PreviewControlError naming the value."""
    args = dict(dt=0.005, preview_steps=10, d=output_row(robot, 0.55), zmp_weight=1.0, jerk_weight=1e-6)
    args.update(kwargs)
    with pytest.raises(PreviewControlError, match=word):
        gain_synthesis(**args)
