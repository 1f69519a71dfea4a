"""Capture point and footstep adjustment (issue #15, heeltoe_controller.capture_point) against the
LIPM's closed forms: ξ = c + ċ/ω, ξ(t) = p + (ξ0 - p) e^{ωt}, and the leg limits of check_footsteps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heeltoe_controller import capture_point as cp
from heeltoe_model.footstep import LEFT, RIGHT, Footstep
from heeltoe_model.polygon import convex_hull
from heeltoe_model.robot import GRAVITY, load_robot
from heeltoe_model.walk_params import WalkParams
from heeltoe_planner.turning import check_footsteps

Z_C = 0.55


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def params():
    return WalkParams(n_steps=4)


@pytest.fixture(scope="module")
def limits(params, robot):
    return cp.StepLimits.from_walk_params(params, robot, max_adjustment=0.3, min_swing_time=0.3)


# step 2 of the table 7.1 walk: the right foot stands at x = 0.6, the left swings from 0 to 1.2
STANCE = Footstep(0.6, -0.115, 0.0, RIGHT)
LIFTOFF = Footstep(0.0, 0.115, 0.0, LEFT)
PLANNED = Footstep(1.2, 0.115, 0.0, LEFT)


def simulate_lipm(c0, cd0, p, omega, t, n=1000):
    """RK4 of c'' = ω² (c - p) with the CoP held at p: (c, ċ) at t."""
    x = np.concatenate((np.asarray(c0, float), np.asarray(cd0, float)))
    h = t / n
    p = np.asarray(p, float)

    def f(x):
        return np.concatenate((x[2:], omega**2 * (x[:2] - p)))

    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x[:2], x[2:]


def test_omega_and_capture_point_closed_forms():
    """ω = √(g/z_c); ξ = c + ċ/ω; from the trunk state with z_c = the measured height by default."""
    w = cp.lipm_omega(Z_C)
    assert w == pytest.approx(math.sqrt(GRAVITY / Z_C))
    xi = cp.capture_point([0.1, -0.2], [0.5, 0.3], w)
    np.testing.assert_allclose(xi, [0.1 + 0.5 / w, -0.2 + 0.3 / w])
    xi2, w2 = cp.capture_point_from_trunk([0.1, -0.2, Z_C], [0.5, 0.3, -0.1])
    assert w2 == pytest.approx(w)
    np.testing.assert_allclose(xi2, xi)
    xi3, w3 = cp.capture_point_from_trunk([0.1, -0.2, 0.6], [0.5, 0.3], z_c=0.5, com_offset_xy=[0.02, 0.0])
    assert w3 == pytest.approx(math.sqrt(GRAVITY / 0.5))
    np.testing.assert_allclose(xi3, [0.12 + 0.5 / w3, -0.2 + 0.3 / w3])


def test_capture_point_prediction_matches_the_integrated_lipm():
    """ξ(t) = p + (ξ0 - p) e^{ωt} equals ξ of the numerically integrated pendulum (constant CoP)."""
    w = cp.lipm_omega(Z_C)
    c0, cd0, p = np.array([0.02, -0.01]), np.array([0.4, -0.15]), np.array([0.05, -0.03])
    xi0 = cp.capture_point(c0, cd0, w)
    for t in (0.1, 0.3, 0.6):
        c, cd = simulate_lipm(c0, cd0, p, w, t)
        np.testing.assert_allclose(cp.capture_point_at(xi0, p, w, t), cp.capture_point(c, cd, w), atol=1e-9)


def test_a_cop_at_the_capture_point_brings_the_com_to_rest_there():
    """p = ξ0: ξ stays put and the CoM converges to it (the definition of 'captured')."""
    w = cp.lipm_omega(Z_C)
    c0, cd0 = np.array([0.0, 0.0]), np.array([0.3, 0.1])
    xi0 = cp.capture_point(c0, cd0, w)
    np.testing.assert_allclose(cp.capture_point_at(xi0, xi0, w, 2.0), xi0)
    c, cd = simulate_lipm(c0, cd0, xi0, w, 3.0)
    np.testing.assert_allclose(c, xi0, atol=1e-3)
    assert np.hypot(*cd) < 1e-2


def test_cop_for_capture_point_inverts_the_prediction():
    """The CoP that takes ξ0 to ξ_T in T, held for T, gives ξ_T."""
    w = cp.lipm_omega(Z_C)
    xi0, xit = np.array([0.1, 0.05]), np.array([0.3, -0.02])
    p = cp.cop_for_capture_point(xi0, xit, w, 0.4)
    np.testing.assert_allclose(cp.capture_point_at(xi0, p, w, 0.4), xit, atol=1e-12)


def test_captured_means_inside_with_the_margin(robot):
    """is_captured: the sole centre is captured, a point 1 cm inside the toe edge with a 2 cm margin is not."""
    poly = STANCE.corners(robot)
    centre = poly.mean(axis=0)
    assert cp.is_captured(centre, poly, 0.02)
    near_toe = np.array([STANCE.toe_x(robot) - 0.01, STANCE.y])
    assert cp.is_captured(near_toe, poly, 0.0) and not cp.is_captured(near_toe, poly, 0.02)
    assert not cp.is_captured([STANCE.toe_x(robot) + 0.01, STANCE.y], poly, 0.0)
    shrunk = cp.sole_polygon(STANCE, robot, 0.02)
    assert shrunk[:, 0].max() == pytest.approx(STANCE.toe_x(robot) - 0.02)
    region = cp.support_region(STANCE, PLANNED, robot)
    assert cp.is_captured([0.9, 0.0], region, 0.02)  # between the feet


P = np.array([0.68, -0.10])  # the CoP the stance foot holds until touchdown (near its toe)
PLANNED_SHORT = Footstep(1.0, 0.115, 0.0, LEFT)  # a 0.4 m step: room to step further


def test_plan_absorbs_a_small_push_but_not_a_large_one(robot):
    """ξ predicted at the planned touchdown (τ = 0.45 s: ξ - p grows 6.7-fold) in the double
    support region: ξ0 - p = (2.5, 1.2) cm is absorbed, (10, 1.2) cm is not (ξ lands beyond the toe)."""
    w = cp.lipm_omega(Z_C)
    assert cp.plan_absorbs(P + [0.025, 0.012], P, w, 0.45, STANCE, PLANNED, robot, 0.02)
    assert not cp.plan_absorbs(P + [0.10, 0.012], P, w, 0.45, STANCE, PLANNED, robot, 0.02)


def adjust(robot, limits, delta, t_elapsed=0.45, planned=PLANNED, margin=0.02):
    """adjust_step with ξ0 = P + delta."""
    w = cp.lipm_omega(Z_C)
    xi0 = P + np.asarray(delta, float)
    return xi0, w, cp.adjust_step(xi0, P, w, STANCE, planned, t_elapsed, limits, robot, margin)


def xi_after(delta, t):
    """Eq. CP-t for ξ0 = P + delta."""
    return P + np.asarray(delta, float) * math.exp(cp.lipm_omega(Z_C) * t)


def test_no_adjustment_when_the_plan_absorbs_it(robot, limits):
    """Absorbed: the planned footstep and timing come back, adjusted False, captured True."""
    xi0, w, r = adjust(robot, limits, [0.025, 0.012])
    assert not r.adjusted and r.captured and r.footstep == PLANNED
    assert r.swing_time == pytest.approx(limits.nominal_swing_time)
    np.testing.assert_allclose(r.xi_touchdown, xi_after([0.025, 0.012], 0.45), atol=1e-12)


def test_a_forward_push_moves_the_footstep_forward_by_the_smallest_amount(robot, limits):
    """A 0.4 m step, ξ(τ_nom) = (1.2, 0.1) ahead of its toe: same timing, the foot moves straight
    forward until ξ(τ_nom) (closed form) lies on its shrunk toe edge: x = 1.2 - 0.112 + 0.02."""
    delta = (np.array([1.2, 0.1]) - P) / math.exp(cp.lipm_omega(Z_C) * 0.45)
    _, _, r = adjust(robot, limits, delta, planned=PLANNED_SHORT)
    assert r.adjusted and r.captured
    assert r.swing_time == pytest.approx(limits.nominal_swing_time)
    np.testing.assert_allclose(r.xi_touchdown, [1.2, 0.1], atol=1e-12)
    assert r.footstep.x == pytest.approx(1.2 - robot.toe_offset + 0.02, abs=1e-7)
    assert r.footstep.y == pytest.approx(PLANNED_SHORT.y, abs=1e-7)


def test_a_harder_push_shortens_the_swing_to_the_reach(robot, limits):
    """The planned 0.6 m step is the longest: the swing ends early, at the latest τ for which
    ξ(τ) = p + (ξ0 - p) e^{ωτ} still reaches the shrunk toe edge of the foot at full reach."""
    delta = [0.113, 0.0369]
    xi0, w, r = adjust(robot, limits, delta, t_elapsed=0.2)
    assert r.adjusted and r.captured
    assert limits.min_swing_time - 1e-9 <= r.swing_time < limits.nominal_swing_time - 1e-3
    np.testing.assert_allclose(r.xi_touchdown, xi_after(delta, r.t_remaining), atol=1e-9)
    assert r.footstep.x - STANCE.x == pytest.approx(limits.max_step_length, abs=1e-7)
    assert r.footstep.toe_x(robot) - 0.02 == pytest.approx(r.xi_touchdown[0], abs=1e-7)
    # the closed-form touchdown time: ξ_x(τ) = toe edge - margin
    tau = math.log((r.footstep.toe_x(robot) - 0.02 - P[0]) / delta[0]) / w
    assert r.t_remaining == pytest.approx(tau, abs=1e-7)
    # one tick later it would not have been captured
    late = xi_after(delta, r.t_remaining + 0.005)
    assert not cp.is_captured(late, cp.support_region(STANCE, r.footstep, robot), 0.02)


def test_a_push_beyond_reach_is_not_captured(robot, limits):
    """Too fast even for the shortest swing and the longest step: captured False, shortest swing,
    footstep at the reach limit."""
    _, _, r = adjust(robot, limits, [0.5, 0.03], t_elapsed=0.2)
    assert r.adjusted and not r.captured
    assert r.swing_time == pytest.approx(limits.min_swing_time)
    assert r.footstep.x - STANCE.x == pytest.approx(limits.max_step_length, abs=1e-9)


def test_an_outward_lateral_push_widens_the_step_within_the_limit(robot, limits):
    """ξ(τ_nom) = (1.0, 0.3), left of the double support: the left foot lands further left, never
    wider than step_width + max_lateral_step, and captures it."""
    delta = (np.array([1.0, 0.3]) - P) / math.exp(cp.lipm_omega(Z_C) * 0.45)
    _, _, r = adjust(robot, limits, delta)
    assert r.adjusted and r.captured
    assert r.swing_time == pytest.approx(limits.nominal_swing_time)
    assert r.footstep.y > PLANNED.y
    assert r.footstep.y - STANCE.y <= limits.max_width + 1e-9
    assert cp.is_captured(r.xi_touchdown, cp.support_region(STANCE, r.footstep, robot), 0.02 - 1e-6)
    # and minimally: 1 mm back towards the planned footstep it is not captured any more (by the
    # criterion adjust_step uses: the hull of the two soles shrunk by the margin)
    f, g = np.array([r.footstep.x, r.footstep.y]), np.array([PLANNED.x, PLANNED.y])
    back = f + 0.001 * (g - f) / np.linalg.norm(g - f)
    hull = convex_hull(np.vstack((cp.sole_polygon(STANCE, robot, 0.02),
                                  cp.sole_polygon(Footstep(*back, 0.0, LEFT), robot, 0.02))))
    assert not cp.is_captured(r.xi_touchdown, hull, 0.0)


def test_an_inward_push_never_crosses_or_collides(robot, limits):
    """ξ heading right (towards the stance foot) with a left swing foot: the footstep stays at
    least foot width + 1 cm left of the stance foot."""
    for dy in (-0.02, -0.05, -0.1):
        _, _, r = adjust(robot, limits, [0.03, dy])
        assert r.footstep.y - STANCE.y >= limits.min_width - 1e-9


@pytest.mark.parametrize("dx", [-0.05, 0.0, 0.03, 0.08, 0.15])
@pytest.mark.parametrize("dy", [-0.04, 0.0, 0.04])
def test_adjusted_footsteps_pass_the_planners_footstep_check(robot, params, limits, dx, dy):
    """Every footstep adjust_step returns is one check_footsteps accepts after the stance foot
    (reach, lateral step, no crossing, no collision during the swing from its lift-off)."""
    _, _, r = adjust(robot, limits, [dx, dy])
    check_footsteps([r.footstep], {RIGHT: STANCE, LEFT: LIFTOFF}, params, robot)


def test_a_right_swing_foot_mirrors_the_left(robot, limits):
    """Mirror the scene in y (right foot swinging): the adjusted footstep is the mirror image."""
    w = cp.lipm_omega(Z_C)
    stance_l = Footstep(STANCE.x, -STANCE.y, 0.0, LEFT)
    planned_r = Footstep(PLANNED.x, -PLANNED.y, 0.0, RIGHT)
    m = np.array([1.0, -1.0])
    for delta in ([0.05, 0.06], [0.113, 0.0369], [0.03, -0.05]):
        xi0 = P + np.array(delta)
        a = cp.adjust_step(xi0, P, w, STANCE, PLANNED, 0.3, limits, robot, 0.02)
        b = cp.adjust_step(xi0 * m, P * m, w, stance_l, planned_r, 0.3, limits, robot, 0.02)
        assert (b.footstep.x, b.footstep.y) == pytest.approx((a.footstep.x, -a.footstep.y), abs=1e-9)
        assert b.swing_time == pytest.approx(a.swing_time) and b.captured == a.captured


@pytest.fixture(scope="module")
def plan(robot, params):
    from heeltoe_planner.plan import make_plan

    return make_plan(params, robot, whole_body=False)


def _plan_xi(plan, t, w):
    k = int(round(t / plan.params.sample_time))
    return cp.capture_point(plan.trunk_pos[k, :2], plan.trunk_vel[k, :2], w)


def test_the_unpushed_plan_needs_no_adjustment_with_the_plan_equivalent_cop(plan, robot, limits):
    """Table 7.1, 4 steps: at 25/50/75 % of every single support, the plan's own ξ with the
    plan-equivalent CoP is absorbed (no adjustment) and predicts the plan's touchdown ξ; a
    deviation Δξ arrives at touchdown as Δξ e^{ωτ} (LIPM linearity)."""
    w = cp.lipm_omega(plan.params.trunk_height)
    for ph in plan.gait.phases_of_kind("ss"):
        stance, planned = ph.feet[ph.support], ph.swing_to
        xi_td = _plan_xi(plan, ph.t1, w)
        assert cp.is_captured(xi_td, cp.support_region(stance, planned, robot), 0.05)
        for f in (0.25, 0.5, 0.75):
            t = ph.t0 + f * (ph.t1 - ph.t0)
            tau = ph.t1 - t
            xi_now = _plan_xi(plan, t, w)
            p_eq = cp.cop_for_capture_point(xi_now, xi_td, w, tau)
            r = cp.adjust_step(xi_now, p_eq, w, stance, planned, t - ph.t0, limits, robot, 0.02)
            assert not r.adjusted and r.footstep == planned, (ph.step_index, f)
            np.testing.assert_allclose(r.xi_touchdown, xi_td, atol=1e-9)
            dxi = np.array([0.01, -0.005])
            np.testing.assert_allclose(cp.capture_point_at(xi_now + dxi, p_eq, w, tau), xi_td + dxi * math.exp(w * tau),
                                       atol=1e-9)


def test_a_push_on_the_plan_is_answered_by_a_step_that_captures_it(plan, robot, limits):
    """Step 2 at mid single support, the trunk pushed forward by 0.25 m/s (20 N s on 80 kg): not
    absorbed; the adjusted step (or earlier touchdown) captures ξ, within the planner's limits."""
    w = cp.lipm_omega(plan.params.trunk_height)
    ph = next(p for p in plan.gait.phases_of_kind("ss") if p.step_index == 2)
    t = 0.5 * (ph.t0 + ph.t1)
    xi_now, xi_td = _plan_xi(plan, t, w), _plan_xi(plan, ph.t1, w)
    p_eq = cp.cop_for_capture_point(xi_now, xi_td, w, ph.t1 - t)
    xi_pushed = xi_now + np.array([0.25 / w, 0.0])  # Δc' = 0.25 m/s: Δξ = Δc' / ω
    stance, planned = ph.feet[ph.support], ph.swing_to
    assert not cp.plan_absorbs(xi_pushed, p_eq, w, ph.t1 - t, stance, planned, robot, 0.02)
    r = cp.adjust_step(xi_pushed, p_eq, w, stance, planned, t - ph.t0, limits, robot, 0.02)
    assert r.adjusted and r.captured
    assert r.swing_time < limits.nominal_swing_time  # at full reach already: the swing ends earlier
    check_footsteps([r.footstep], {ph.support: stance, ph.swing: ph.swing_from}, plan.params, robot)


def test_bad_inputs_are_refused_naming_the_value(robot, limits):
    """Non-finite states, z_c <= 0, a swing time beyond the nominal, the same foot twice, bad limits."""
    w = cp.lipm_omega(Z_C)
    with pytest.raises(cp.CapturePointError, match="z_c = 0"):
        cp.lipm_omega(0.0)
    with pytest.raises(cp.CapturePointError, match="c = "):
        cp.capture_point([math.nan, 0.0], [0.0, 0.0], w)
    with pytest.raises(cp.CapturePointError, match="t = -1"):
        cp.capture_point_at([0, 0], [0, 0], w, -1.0)
    with pytest.raises(cp.CapturePointError, match="t_elapsed = 2"):
        cp.adjust_step([0.9, 0.0], [0.6, -0.1], w, STANCE, PLANNED, 2.0, limits, robot)
    with pytest.raises(cp.CapturePointError, match="must be the two feet"):
        cp.adjust_step([0.9, 0.0], [0.6, -0.1], w, STANCE, Footstep(1.2, -0.115, 0.0, RIGHT), 0.1, limits, robot)
    with pytest.raises(cp.CapturePointError, match="min_swing_time = 2"):
        cp.StepLimits(0.6, 0.43, 0.13, 0.3, 2.0, 0.9)
    with pytest.raises(cp.CapturePointError, match="max_width"):
        cp.StepLimits(0.6, 0.1, 0.13, 0.3, 0.3, 0.9)
    with pytest.raises(cp.CapturePointError, match="margin"):
        cp.sole_polygon(STANCE, robot, 0.5)
