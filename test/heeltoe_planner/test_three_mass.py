"""Three-mass trunk BVP (thesis 4.2, eq. 4.3-4.9 with eq. 2.3-2.4) and the feet of swing.py."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from heeltoe_model.finite_difference import second_difference
from heeltoe_model.robot import GRAVITY, load_robot
from heeltoe_model.walk_params import InfeasibleGaitError, PlanningError, WalkParams
from heeltoe_planner.plan import Motion, plan_motion
from heeltoe_planner.swing import (
    CONTACT_FLAT,
    CONTACT_HEEL,
    CONTACT_SWING,
    CONTACT_TOE,
    contact_edge_height,
    foot_trajectories,
    lowest_sole_height,
)
from heeltoe_planner.three_mass import PointMass, multi_mass_zmp, solve_trunk, zmp_to_com

ROBOT = load_robot()
MM = 1e-3


@pytest.fixture(scope="module")
def motion() -> Motion:
    return plan_motion(WalkParams(), ROBOT)


@pytest.fixture(scope="module")
def flat_motion() -> Motion:
    return plan_motion(WalkParams(heel_toe=False, step_length=0.5), ROBOT)


def _reference(m: Motion, t: np.ndarray) -> np.ndarray:
    """The trunk's reference (ch. 3 ZMP plus the rest correction) evaluated analytically at t."""
    return np.asarray(m.zmp_traj.evaluate(t)) + m.trunk.correction_at(t)


def test_reference_correction_in_closed_form(motion: Motion):
    """The rest correction evaluated in closed form equals the sampled one."""
    assert np.abs(_reference(motion, motion.t) - motion.trunk.zmp).max() < 1e-12


def _three_mass_at(m: Motion, t: np.ndarray, trunk_pos: np.ndarray, trunk_acc: np.ndarray) -> np.ndarray:
    feet = foot_trajectories(m.gait, t, m.transition)
    masses = [PointMass(ROBOT.leg_mass, f.point(0.0)[0], f.point(0.0)[2]) for f in feet.values()]
    masses.append(PointMass(ROBOT.trunk_mass, trunk_pos, trunk_acc))
    return multi_mass_zmp(masses)


def test_three_mass_zmp_equals_reference_at_every_sample(motion: Motion):
    """Eq. (2.3)-(2.4) of the planned masses (discrete trunk acceleration) equals the reference within 1 mm."""
    err = np.abs(motion.zmp3 - motion.trunk.zmp)
    assert err.max() < 1 * MM
    assert np.median(err) < 1e-9  # the BVP is exact at the interior samples


def test_bvp_converges_on_a_finer_grid(motion: Motion):
    """The trunk solved on a 5x finer grid agrees with the plan's at the common samples within 1 mm,
    and the plan's trunk with the fine grid's accelerations meets the reference within 1 mm."""
    fine = plan_motion(motion.params, ROBOT, dt=motion.params.sample_time / 5)
    common = np.searchsorted(fine.t, motion.t - 1e-12)
    assert np.allclose(fine.t[common], motion.t, atol=1e-9)
    assert np.abs(fine.trunk.pos[common] - motion.trunk.pos).max() < 1 * MM
    zmp = _three_mass_at(motion, motion.t, motion.trunk.pos, fine.trunk.acc[common])
    assert np.abs(zmp - motion.trunk.zmp)[1:-1].max() < 1 * MM


def test_trunk_starts_and_ends_at_rest_over_the_stand_pose(motion: Motion):
    """The trunk starts at the feet's midpoint and ends over the final one, at rest (x_1 = x_0, x_N-2 = x_N-1)."""
    tr = motion.trunk
    assert np.allclose(tr.pos[0], [0.0, 0.0, motion.params.trunk_height], atol=1e-9)
    end_x = (motion.params.n_steps - 1) * motion.params.step_length
    assert np.allclose(tr.pos[-1], [end_x, 0.0, motion.params.trunk_height], atol=1e-9)
    assert np.abs(tr.pos[1] - tr.pos[0]).max() < 1e-9 and np.abs(tr.pos[-1] - tr.pos[-2]).max() < 1e-9
    assert np.abs(tr.vel[[0, -1]]).max() < 1e-6 and np.abs(tr.acc[[0, -1]]).max() < 1e-6


def test_rest_correction_only_in_start_and_end_phases(motion: Motion):
    """The rest correction of the reference vanishes outside the start and end phases."""
    t = motion.t
    inside = (t > motion.params.start_time) & (t < motion.gait.duration - motion.params.end_time)
    assert np.abs(motion.trunk.correction[inside]).max() == 0.0
    assert np.abs(motion.trunk.zmp[[0, -1]] - motion.trunk.pos[[0, -1], :2]).max() < 1e-9
    assert np.abs(motion.trunk.correction).max() > 0.0


def test_corrected_reference_stays_in_support_polygon(motion: Motion):
    """The corrected reference ZMP stays inside (or on the edge of) the support polygon."""
    from heeltoe_planner.support_polygon import signed_distances

    d = signed_distances(motion.gait, motion.t, motion.trunk.zmp, mode="thesis")
    assert d.min() > -1e-9


def test_flat_baseline_feet_never_pitch(flat_motion: Motion):
    """The flat-foot baseline (heel_toe False) has zero foot pitch everywhere and no heel/toe contacts."""
    for f in flat_motion.feet.values():
        assert np.abs(f.pose[:, 3]).max() == 0.0 and np.abs(f.vel[:, 3]).max() == 0.0
        assert not np.any(np.isin(f.contact, [CONTACT_HEEL, CONTACT_TOE]))
    assert np.abs(flat_motion.zmp3 - flat_motion.trunk.zmp).max() < 1 * MM


def _check_feet(m: Motion) -> None:
    for f in m.feet.values():
        edge = contact_edge_height(ROBOT, f)
        assert np.nanmax(np.abs(edge)) < 1e-6  # edges in contact on the ground
        assert lowest_sole_height(ROBOT, f).min() > -1e-9  # nothing below it
        assert np.all(np.isin(f.contact, [CONTACT_SWING, CONTACT_FLAT, CONTACT_HEEL, CONTACT_TOE]))


def test_feet_contacts_on_the_ground_and_nothing_below(motion: Motion, flat_motion: Motion):
    """Heel / toe edges in contact are at z = 0 ± 1e-6 m and no point of a sole goes below the ground."""
    _check_feet(motion)
    _check_feet(flat_motion)


def test_heel_toe_contacts_in_double_support(motion: Motion):
    """In every DS but the last the rear foot is on its toe and the front foot on its heel."""
    g = motion.gait
    for ph in g.phases_of_kind("ds"):
        k = np.flatnonzero((motion.t > ph.t0) & (motion.t < ph.t1))
        rear, front = ph.rear.side, ph.front.side
        want = (CONTACT_FLAT, CONTACT_FLAT) if ph.last_step else (CONTACT_TOE, CONTACT_HEEL)
        assert np.all(motion.feet[rear].contact[k] == want[0]) and np.all(motion.feet[front].contact[k] == want[1])


def test_feet_derivatives_match_finite_differences(motion: Motion):
    """The feet's analytic velocities and accelerations match central differences on a fine grid."""
    t = np.linspace(0.0, motion.gait.duration, 40001)
    feet = foot_trajectories(motion.gait, t, motion.transition)
    for f in feet.values():
        for xi in (ROBOT.heel_offset, 0.0, ROBOT.toe_offset):
            pos, vel, acc = f.point(xi)
            fd_v = np.gradient(pos, t, axis=0)
            fd_a = np.gradient(vel, t, axis=0)
            assert np.abs(fd_v - vel)[2:-2].max() < 2e-3 * max(1.0, np.abs(vel).max())
            assert np.abs(fd_a - acc)[2:-2].max() < 2e-2 * max(1.0, np.abs(acc).max())


def test_feet_are_c2_across_phase_boundaries(motion: Motion):
    """Pose, velocity and acceleration of each foot are continuous at every phase boundary."""
    eps = 1e-7
    for ph in motion.gait.phases[1:]:
        t = np.array([ph.t0 - eps, ph.t0 + eps])
        for f in foot_trajectories(motion.gait, t, motion.transition).values():
            assert np.abs(np.diff(f.pose, axis=0)).max() < 1e-5
            assert np.abs(np.diff(f.vel, axis=0)).max() < 1e-3
            assert np.abs(np.diff(f.acc, axis=0)).max() < 1e-1


def test_zmp_to_com_closed_form():
    """For p = A sin(k t) and matching end conditions the single-mass BVP returns x = p / (1 + h k² / g)."""
    h, A, k = 0.55, 0.05, 2.0
    t = np.arange(0, 3001) * 0.002
    p = A * np.sin(k * t)
    x_exact = p / (1.0 + h * k * k / GRAVITY)
    sol = zmp_to_com(t, np.column_stack([p, 0.5 * p]), h, (x_exact[0], 0.5 * x_exact[0]), (x_exact[-1], 0.5 * x_exact[-1]))
    assert np.abs(sol.pos[:, 0] - x_exact).max() < 1e-6
    assert np.abs(sol.pos[:, 1] - 0.5 * x_exact).max() < 1e-6
    cart = sol.pos[:, :2] - h / GRAVITY * second_difference(t, sol.pos[:, :2])
    assert np.abs(cart - np.column_stack([p, 0.5 * p]))[1:-1].max() < 1e-12


def test_zmp_to_com_constant_reference_stays_put():
    """A constant ZMP with the COM starting and ending on it gives a COM at rest on it (rest correction 0)."""
    t = np.arange(0, 1001) * 0.005
    p = np.tile([0.3, -0.1], (t.size, 1))
    sol = zmp_to_com(t, p, 0.6, (0.3, -0.1), (0.3, -0.1), start_time=0.5, end_time=0.5)
    assert np.abs(sol.pos[:, :2] - p).max() < 1e-9 and np.abs(sol.correction).max() < 1e-9


def test_forward_integration_would_diverge_but_bvp_does_not(motion: Motion):
    """Integrating the LIPM forward from the BVP's own initial state with a 1 µm error diverges by
    metres, while the BVP solution stays within 0.5 m of the reference ZMP (why we solve a BVP)."""
    t, h = motion.t, motion.params.trunk_height
    om2 = GRAVITY / h
    x = np.empty(t.size)
    x[0], x[1] = motion.trunk.pos[0, 1], motion.trunk.pos[1, 1] + 1e-6
    dt = t[1] - t[0]
    p = motion.trunk.zmp[:, 1]
    for i in range(1, t.size - 1):
        x[i + 1] = 2 * x[i] - x[i - 1] + dt * dt * om2 * (x[i] - p[i])
    assert np.abs(x).max() > 1.0
    assert np.abs(motion.trunk.pos[:, 1] - p).max() < 0.5


def test_bad_inputs_raise():
    """solve_trunk refuses non-increasing times and mismatched shapes with PlanningError."""
    t = np.arange(10) * 0.1
    with pytest.raises(PlanningError):
        solve_trunk(t[::-1], np.zeros((10, 2)), (), 1.0, 0.5, (0, 0), (0, 0))
    with pytest.raises(PlanningError):
        solve_trunk(t, np.zeros((9, 2)), (), 1.0, 0.5, (0, 0), (0, 0))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(
    step_length=st.floats(0.3, 0.8),
    trunk_height=st.floats(0.45, 0.65),
    step_time=st.floats(0.7, 1.5),
    dsr=st.floats(0.08, 0.4),
    n_steps=st.sampled_from([2, 4, 6]),
    heel_toe=st.booleans(),
    step_width=st.floats(0.17, 0.3),
)
def test_random_sets_three_mass_zmp_and_feet(step_length, trunk_height, step_time, dsr, n_steps, heel_toe, step_width):
    """For random feasible walks: three-mass ZMP = reference within 1 mm, contact edges on the ground,
    no sole below it, trunk at rest at both ends (IK-free part of the plan)."""
    try:
        params = WalkParams(
            n_steps=n_steps, step_length=step_length, trunk_height=trunk_height, step_time=step_time,
            double_support_ratio=dsr, step_width=step_width, heel_toe=heel_toe, start_time=0.7, end_time=0.8,
        )
        m = plan_motion(params, ROBOT)
    except InfeasibleGaitError:
        assume(False)
        return
    assert np.abs(m.zmp3 - m.trunk.zmp).max() < 1 * MM
    _check_feet(m)
    assert np.abs(m.trunk.pos[1] - m.trunk.pos[0]).max() < 1e-9
    if m.transition is not None:
        assert m.transition.max_residual < 1e-6
