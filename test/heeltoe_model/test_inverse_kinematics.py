"""Tests of the leg IK (thesis 6.4): analytic, numerical (DLS + restarts), sampling database
(Algorithm 1) and the orientation metrics of eq. 6.7-6.11."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heeltoe_model.inverse_kinematics import (
    AnalyticLegIK,
    IKError,
    NumericalLegIK,
    SamplingLegIK,
    SamplingSettings,
    clear_memory_cache,
    make_ik,
    mrp_from_quat,
    quat_from_mrp,
    quaternion_chordal_distance,
    quaternion_inner_distance,
    quaternion_log_distance,
    se3_distance,
    walking_like_targets,
)
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import load_robot
from heeltoe_model.rotations import quat_from_matrix_many, rot_y, rot_z, rotation_angle_between, rotation_matrix_from_quat

SIDES = ("l_", "r_")


@pytest.fixture(scope="module")
def analytic(robot):
    return AnalyticLegIK(robot)


@pytest.fixture(scope="module")
def numerical(robot, kin):
    return NumericalLegIK(robot, kin)


@pytest.fixture(scope="module")
def sampling_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("ik_cache")


@pytest.fixture(scope="module")
def sampling(robot, sampling_cache):
    return SamplingLegIK(robot, cache_dir=sampling_cache)


@pytest.fixture(scope="module")
def targets(robot):
    """Walking-like sole targets per side: under/ahead/behind the hip, pitch ±40°, h 0.5-0.65 m."""
    return {s: walking_like_targets(robot, s, 150, seed=11) for s in SIDES}


def fk_errors(kin, side, q, R, p):
    Rf, pf = kin.leg_fk_many(side, q)
    return np.linalg.norm(pf - p, axis=1), rotation_angle_between(Rf, R)


def random_limited_q(rng, robot, n, knee_min=0.05):
    lo, hi = robot.joint_position_bounds()
    q = rng.uniform(lo[:6], hi[:6], (n, 6))
    q[:, 3] = rng.uniform(knee_min, hi[3], n)
    return q


# ---- walking-like targets -------------------------------------------------------------
def test_walking_targets_cover_the_requested_workspace(robot, targets):
    """The walking-like targets span foot ahead/behind, toe-up/heel-up to ~40° and hip heights 0.5-0.65."""
    for side in SIDES:
        R, p = targets[side]
        pitch = np.arctan2(R[:, 0, 2], R[:, 0, 0])
        assert pitch.min() < -math.radians(35) and pitch.max() > math.radians(35)
        assert p[:, 0].min() < -0.2 and p[:, 0].max() > 0.2
        assert -p[:, 2].max() < 0.5 and -p[:, 2].min() > 0.6


# ---- analytic -------------------------------------------------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_analytic_fk_of_ik_returns_the_target(kin, analytic, targets, side):
    """Analytic IK: FK(IK(x)) = x within 1e-9 m and 1e-9 rad on walking-like targets."""
    R, p = targets[side]
    q = np.array([analytic.solve(side, R[i], p[i]) for i in range(len(p))])
    dp, dr = fk_errors(kin, side, q, R, p)
    assert dp.max() < 1e-9 and dr.max() < 1e-9


@pytest.mark.parametrize("side", SIDES)
def test_analytic_ik_of_fk_returns_the_joints(robot, kin, analytic, side):
    """Analytic IK recovers any joint vector inside the limits with a bent knee (the solution is unique)."""
    q = random_limited_q(np.random.default_rng(12), robot, 500)
    R, p = kin.leg_fk_many(side, q)
    q_ik = analytic.solve_many(side, R, p)
    np.testing.assert_allclose(q_ik, q, atol=1e-9)


@settings(derandomize=True, max_examples=25, deadline=None)
@given(st.floats(0.005, 0.12), st.integers(0, 2**31 - 1))
def test_analytic_ik_with_ankle_height(ankle_height, seed):
    """With the ankle above the sole (ankle_height > 0) FK(IK(x)) = x and IK(FK(q)) = q."""
    robot = dataclasses.replace(load_robot(), ankle_height=ankle_height)
    kin_h = RobotKinematics(robot)
    ik = AnalyticLegIK(robot)
    q = random_limited_q(np.random.default_rng(seed), robot, 20)
    for side in SIDES:
        R, p = kin_h.leg_fk_many(side, q)
        for i in range(len(q)):
            qi = ik.solve(side, R[i], p[i])
            np.testing.assert_allclose(qi, q[i], atol=1e-9)
            Rf, pf = kin_h.leg_fk_pinocchio(side, qi)
            np.testing.assert_allclose(pf, p[i], atol=1e-9)
            assert rotation_angle_between(Rf, R[i]) < 1e-9


@pytest.mark.parametrize("side", SIDES)
def test_analytic_solve_many_equals_solve(analytic, targets, side):
    """The vectorised analytic IK equals the scalar one."""
    R, p = targets[side]
    q = analytic.solve_many(side, R, p)
    for i in range(0, len(p), 7):
        np.testing.assert_allclose(q[i], analytic.solve(side, R[i], p[i]), atol=1e-13)


def test_analytic_out_of_reach_names_the_distance(robot, analytic):
    """A target 0.1 m beyond full extension raises IKError 'out of reach by 0.100000 m'."""
    p = robot.hip_offsets["l_"] - [0.0, 0.0, robot.leg_length + 0.1]
    with pytest.raises(IKError, match=r"l_sole target .* out of reach by 0\.100000 m"):
        analytic.solve("l_", np.eye(3), p)
    R = np.tile(np.eye(3), (3, 1, 1))
    P = np.stack([p, p + [0, 0, 0.2], p + [0, 0, 0.25]])
    with pytest.raises(IKError, match=r"sample 0 of 3 \(1 unreachable\)"):
        analytic.solve_many("l_", R, P)


def test_analytic_joint_limit_violation_names_the_joint(robot, analytic):
    """A foot yawed by 1 rad needs hip_yaw = 1 rad > 0.6: IKError names r_hip_yaw and its limits."""
    p = robot.hip_offsets["r_"] - [0.0, 0.0, 0.55]
    with pytest.raises(IKError, match=r"joint limit violated: r_hip_yaw = 1\.000000 rad outside \[-0\.6, 0\.6\]"):
        analytic.solve("r_", rot_z(1.0), p)


def test_analytic_saturate_never_raises_for_far_targets(robot, kin):
    """saturate=True: an out-of-reach target gives a straight knee aimed at it, within the limits."""
    ik = AnalyticLegIK(robot, saturate=True)
    hip = robot.hip_offsets["l_"]
    p = hip + np.array([0.1, 0.0, -0.75])
    q = ik.solve("l_", np.eye(3), p)
    assert q[3] == pytest.approx(0.0, abs=1e-7)
    _, pf = kin.leg_fk("l_", q)
    np.testing.assert_allclose((pf - hip) / np.linalg.norm(pf - hip), (p - hip) / np.linalg.norm(p - hip), atol=1e-9)
    np.testing.assert_allclose(ik.solve_many("l_", np.eye(3)[None], p[None])[0], q, atol=1e-12)


def test_ik_rejects_a_bad_side(analytic, numerical):
    """An unknown side raises IKError naming it."""
    for ik in (analytic, numerical):
        with pytest.raises(IKError, match="'m_'"):
            ik.solve("m_", np.eye(3), np.zeros(3))


# ---- numerical ------------------------------------------------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_numerical_fk_of_ik_returns_the_target_within_limits(robot, kin, numerical, targets, side):
    """Numerical IK: FK(IK(x)) = x within 1e-6 m/rad, joints inside their limits, <= 3 attempts."""
    R, p = targets[side]
    lo, hi = numerical.lower[side], numerical.upper[side]
    q = np.empty((len(p), 6))
    attempts = []
    for i in range(len(p)):
        q[i] = numerical.solve(side, R[i], p[i])
        attempts.append(numerical.last_attempts)
    dp, dr = fk_errors(kin, side, q, R, p)
    assert dp.max() < 1e-6 and dr.max() < 1e-6
    assert np.all(q >= lo) and np.all(q <= hi)
    assert max(attempts) <= 3


def test_numerical_restarts_recover_from_a_bad_seed(kin, numerical, targets):
    """From a seed with the knee bent backwards at its limit the restarts still find the pose."""
    R, p = targets["l_"]
    bad = np.array([0.6, -0.6, 1.2, -0.05, 1.2, 0.6])
    for i in range(10):
        q = numerical.solve("l_", R[i], p[i], q_seed=bad)
        dp, dr = fk_errors(kin, "l_", q[None], R[i : i + 1], p[i : i + 1])
        assert dp[0] < 1e-6 and dr[0] < 1e-6


def test_numerical_unreachable_targets_raise(robot, numerical):
    """Out of reach fails at once; a joint-limit-infeasible pose fails after the restarts."""
    p = robot.hip_offsets["l_"] - [0.0, 0.0, robot.leg_length + 0.05]
    with pytest.raises(IKError, match="out of reach by 0.050000 m"):
        numerical.solve("l_", np.eye(3), p)
    with pytest.raises(IKError, match="no solution within the joint limits after 10 attempts"):
        numerical.solve("l_", rot_z(1.2), robot.hip_offsets["l_"] - [0, 0, 0.55])
    assert numerical.last_attempts == numerical.max_attempts


@pytest.mark.parametrize("side", SIDES)
def test_numerical_solve_many_warm_start_equals_analytic(analytic, numerical, targets, side):
    """Warm-started numerical solve_many agrees with the analytic IK within 1e-6 rad."""
    R, p = targets[side]
    q_num = numerical.solve_many(side, R[:40], p[:40])
    np.testing.assert_allclose(q_num, analytic.solve_many(side, R[:40], p[:40]), atol=1e-6)


# ---- sampling --------------------------------------------------------------------------
def test_sampling_database_is_consistent(robot, kin, sampling):
    """Every stored sample is inside the joint limits, in its own cell, and its stored pose is its FK."""
    lo, hi = robot.joint_position_bounds()
    res = sampling.settings.resolution
    hip = robot.hip_offsets["l_"]
    total = 0
    for key, cell in list(sampling._cells.items())[::37]:
        assert np.all(cell.q >= lo[:6]) and np.all(cell.q <= hi[:6])
        np.testing.assert_array_equal(np.floor(cell.p / res).astype(int), np.tile(key, (len(cell.q), 1)))
        R, p = kin.leg_fk_many("l_", cell.q)
        np.testing.assert_allclose(p - hip, cell.p, atol=1e-12)
        q = quat_from_matrix_many(R)
        np.testing.assert_allclose(q, cell.quat, atol=1e-12)
        total += len(cell.q)
    assert total > 0
    assert sampling.n_samples == sampling.settings.n_samples


@pytest.mark.parametrize("side", SIDES)
def test_sampling_fk_of_ik_is_within_the_cell(kin, sampling, targets, side):
    """Sampling IK (raw): FK(IK(x)) lies in the target's cell, so within resolution·√3 of x."""
    R, p = targets[side]
    q = sampling.solve_many(side, R, p)
    dp, _ = fk_errors(kin, side, q, R, p)
    assert dp.max() <= sampling.position_tolerance
    _, pf = kin.leg_fk_many(side, q)
    hip = kin.geometry.hip_point(side)
    res = sampling.settings.resolution
    mirror = np.array([1.0, -1.0 if side == "r_" else 1.0, 1.0])
    np.testing.assert_array_equal(np.floor((pf - hip) * mirror / res), np.floor((p - hip) * mirror / res))


@pytest.mark.parametrize("side", SIDES)
def test_sampling_returns_the_eq_6_7_nearest_sample_of_the_cell(robot, sampling, targets, side):
    """The answer minimises eq. (6.7) over all samples of the target's cell (brute force)."""
    R, p = targets[side]
    q = sampling.solve_many(side, R[:30], p[:30])
    for i in range(30):
        Rl, pl = sampling._to_left(side, R[i], p[i])
        cell = sampling._cells[tuple(np.floor(pl / sampling.settings.resolution).astype(int))]
        quat = quat_from_matrix_many(Rl[None])[0]
        rho = se3_distance(cell.p, cell.quat, pl, quat, sampling.w_t, sampling.w_r)
        best = cell.q[int(np.argmin(rho))]
        if side == "r_":
            best = best * [-1, -1, 1, 1, 1, -1]
        np.testing.assert_allclose(q[i], best, atol=0)


def test_sampling_solve_equals_solve_many_and_mirrors(sampling, targets):
    """Scalar and vectorised sampling queries agree; the right leg is the left leg mirrored."""
    R, p = targets["l_"]
    q_many = sampling.solve_many("l_", R[:20], p[:20])
    for i in range(20):
        np.testing.assert_array_equal(sampling.solve("l_", R[i], p[i]), q_many[i])
    s = np.array([1.0, -1.0, 1.0])
    R_r = R[:20] * s[:, None] * s[None, :]
    p_r = p[:20] * s
    np.testing.assert_allclose(sampling.solve_many("r_", R_r, p_r), q_many * [-1, -1, 1, 1, 1, -1], atol=0)


def test_sampling_unreachable_target_fails_fast_with_empty_cell(robot, sampling):
    """A target outside the database raises IKError 'not in the reachable database' (empty cell)."""
    p = robot.hip_offsets["l_"] - [0.0, 0.0, 0.9]
    with pytest.raises(IKError, match="not in the reachable database"):
        sampling.solve("l_", np.eye(3), p)
    with pytest.raises(IKError, match="sample 1 of 2"):
        sampling.solve_many("l_", np.tile(np.eye(3), (2, 1, 1)), np.stack([p + [0, 0, 0.35], p]))


def test_make_ik_sampling_refines_and_seeds_targets_outside_the_database(robot, kin, sampling, sampling_cache):
    """make_ik('sampling') is the thesis' use of the database: its answer seeds a numerical solve
    (refine=True); a reachable target the raw database refuses (feet 0.1 m sideways of the hip,
    as table 7.1's trunk sway puts them; the database samples ±0.06 m) takes the database's
    nearest sample as its seed and is solved exactly."""
    ik = make_ik("sampling", robot, cache_dir=sampling_cache)
    assert ik.refine
    R = np.tile(np.eye(3), (3, 1, 1))
    p = robot.hip_offsets["l_"] + np.array([[-0.30, 0.10, -0.47], [0.0, 0.10, -0.5], [0.2, -0.09, -0.5]])
    with pytest.raises(IKError, match="not in the reachable database"):
        sampling.solve_many("l_", R, p)
    for side, sgn in (("l_", 1.0), ("r_", -1.0)):
        pp = p * [1.0, sgn, 1.0]
        q = ik.solve_many(side, R, pp)
        dp, dr = fk_errors(kin, side, q, R, pp)
        assert dp.max() < 1e-6 and dr.max() < 1e-6
        np.testing.assert_array_equal(ik.solve(side, R[1], pp[1]), q[1])


def test_sampling_cache_reload_gives_identical_answers(robot, sampling, sampling_cache, targets):
    """A second database with the same robot and settings loads from the disk cache and answers identically."""
    clear_memory_cache()
    again = SamplingLegIK(robot, cache_dir=sampling_cache)
    assert again.loaded_from_cache and again.cache_path() == sampling.cache_path()
    R, p = targets["l_"]
    np.testing.assert_array_equal(again.solve_many("l_", R, p), sampling.solve_many("l_", R, p))


def test_sampling_is_seeded_and_the_cache_key_follows_the_settings(robot, tmp_path):
    """Joint samples are a deterministic function of the seed, and the seed is part of the cache key."""
    small = SamplingSettings(n_samples=2000)
    a = SamplingLegIK(robot, small, cache_dir=tmp_path)
    b = SamplingLegIK(robot, dataclasses.replace(small, seed=small.seed + 1), cache_dir=tmp_path)
    np.testing.assert_array_equal(a.sample_joints(), a.sample_joints())
    assert not np.array_equal(a.sample_joints(), b.sample_joints())
    assert a.cache_key() != b.cache_key()
    assert not b.loaded_from_cache
    clear_memory_cache()
    assert SamplingLegIK(robot, small, cache_dir=tmp_path).loaded_from_cache


def test_sampling_refined_is_exact(robot, kin, sampling_cache, targets):
    """refine=True polishes the raw database answer to FK(IK(x)) = x within 1e-6."""
    ik = SamplingLegIK(robot, refine=True, kinematics=kin, cache_dir=sampling_cache)
    R, p = targets["r_"]
    q = ik.solve_many("r_", R[:40], p[:40])
    dp, dr = fk_errors(kin, "r_", q, R[:40], p[:40])
    assert dp.max() < 1e-6 and dr.max() < 1e-6


# ---- all three agree -----------------------------------------------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_all_methods_agree_on_walking_poses(kin, analytic, numerical, sampling, targets, side):
    """Analytic, numerical and sampling IK agree: each FK(IK(x)) = x within its tolerance, numerical
    joints = analytic joints within 1e-6 rad, raw sampling joints within 0.3 rad (the database's
    joint-space sample spacing)."""
    R, p = targets[side]
    sols = {}
    for ik in (analytic, numerical, sampling):
        q = ik.solve_many(side, R, p)
        dp, dr = fk_errors(kin, side, q, R, p)
        assert dp.max() <= ik.position_tolerance, ik.method
        assert dr.max() <= ik.orientation_tolerance, ik.method
        sols[ik.method] = q
    np.testing.assert_allclose(sols["numerical"], sols["analytic"], atol=1e-6)
    assert np.abs(sols["sampling"] - sols["analytic"]).max() < 0.3


def test_make_ik_builds_each_method(robot, sampling_cache):
    """make_ik returns the solver named by ik_method and rejects unknown names."""
    assert isinstance(make_ik("analytic", robot), AnalyticLegIK)
    assert isinstance(make_ik("numerical", robot), NumericalLegIK)
    assert isinstance(make_ik("sampling", robot, cache_dir=sampling_cache), SamplingLegIK)
    with pytest.raises(IKError, match="'trac_ik' must be one of"):
        make_ik("trac_ik", robot)


# ---- orientation metrics (eq. 6.7-6.11) --------------------------------------------------
quats = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1).map(
    lambda v: np.asarray(v) / np.linalg.norm(v)
)


@settings(derandomize=True, max_examples=200, deadline=None)
@given(quats, quats, quats)
def test_eq_6_8_is_a_metric(a, b, c):
    """Eq. (6.8) ‖log(Q1⁻¹Q2)‖: zero on itself, symmetric, sign-invariant, triangle inequality."""
    assert quaternion_log_distance(a, a) == pytest.approx(0.0, abs=1e-7)
    assert quaternion_log_distance(a, b) == pytest.approx(quaternion_log_distance(b, a), abs=1e-12)
    assert quaternion_log_distance(a, -b) == pytest.approx(quaternion_log_distance(a, b), abs=1e-12)
    assert quaternion_log_distance(a, c) <= quaternion_log_distance(a, b) + quaternion_log_distance(b, c) + 1e-12


@settings(derandomize=True, max_examples=100, deadline=None)
@given(quats, quats)
def test_eq_6_8_is_half_the_rotation_angle(a, b):
    """Eq. (6.8) equals half the geodesic angle between the rotation matrices."""
    ang = rotation_angle_between(rotation_matrix_from_quat(a), rotation_matrix_from_quat(b))
    assert quaternion_log_distance(a, b) == pytest.approx(0.5 * ang, abs=1e-7)


@settings(derandomize=True, max_examples=100, deadline=None)
@given(quats, quats, quats)
def test_eq_6_9_ranks_like_eq_6_8_and_its_root_is_a_metric(a, b, c):
    """Eq. (6.9) 1-|λ| is a monotone function of eq. (6.8) (same neighbour ranking); sqrt(2(1-|λ|))
    satisfies the triangle inequality."""
    for x, y in ((a, b), (a, c), (b, c)):
        assert quaternion_inner_distance(x, y) == pytest.approx(1.0 - math.cos(quaternion_log_distance(x, y)), abs=1e-9)
    assert quaternion_inner_distance(a, b, w_r=3.0) == pytest.approx(3.0 * quaternion_inner_distance(a, b))
    d = quaternion_chordal_distance
    assert d(a, b) == pytest.approx(math.sqrt(2.0 * quaternion_inner_distance(a, b)), abs=1e-6)
    assert d(a, c) <= d(a, b) + d(b, c) + 1e-12


def test_eq_6_9_itself_violates_the_triangle_inequality():
    """The thesis' claim fails: rotations by 0, a, 2a about one axis give ρ(0,2a) > ρ(0,a) + ρ(a,2a)."""
    def qz(angle):
        return np.array([0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)])

    a = 0.4
    lhs = quaternion_inner_distance(qz(0.0), qz(2 * a))
    rhs = quaternion_inner_distance(qz(0.0), qz(a)) + quaternion_inner_distance(qz(a), qz(2 * a))
    assert lhs > rhs


@settings(derandomize=True, max_examples=100, deadline=None)
@given(quats)
def test_mrp_round_trip_eq_6_10_6_11(q):
    """Eq. (6.11) inverts eq. (6.10) (up to the sign of Q), with |r| = tan(θ/4) <= 1."""
    r = mrp_from_quat(q)
    back = quat_from_mrp(r)
    assert min(np.abs(back - q).max(), np.abs(back + q).max()) < 1e-9
    theta = 2.0 * math.acos(min(1.0, abs(q[3])))
    assert np.linalg.norm(r) == pytest.approx(math.tan(theta / 4.0), abs=1e-9)
    assert np.linalg.norm(r) <= 1.0 + 1e-12


@settings(derandomize=True, max_examples=100, deadline=None)
@given(quats, quats, quats, st.integers(0, 1000))
def test_eq_6_7_is_a_metric_on_se3(a, b, c, seed):
    """Eq. (6.7) with eq. (6.8): symmetric and satisfies the triangle inequality."""
    rng = np.random.default_rng(seed)
    p0, p1, p2 = rng.normal(size=(3, 3))
    d01 = se3_distance(p0, a, p1, b, 1.0, 0.3)
    assert d01 == pytest.approx(se3_distance(p1, b, p0, a, 1.0, 0.3))
    assert se3_distance(p0, a, p2, c, 1.0, 0.3) <= d01 + se3_distance(p1, b, p2, c, 1.0, 0.3) + 1e-12


def test_mrp_key_distance_approximates_eq_6_8_for_small_rotations():
    """For small rotations 2‖Δr‖ (the kD-tree's rotation key) ≈ eq. (6.8) = θ/2."""
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    for theta in (0.01, 0.05, 0.1):
        R = rot_y(theta)
        q1 = quat_from_matrix_many(R[None])[0]
        key = 2.0 * np.linalg.norm(mrp_from_quat(q1) - mrp_from_quat(q0))
        assert key == pytest.approx(quaternion_log_distance(q0, q1), rel=1e-3)


def test_sampling_rebuilds_a_corrupt_cache(robot, tmp_path):
    """A corrupt cache file is not trusted: the database is rebuilt and the file rewritten."""
    small = SamplingSettings(n_samples=2000)
    first = SamplingLegIK(robot, small, cache_dir=tmp_path)
    first.cache_path().write_bytes(b"not an npz file")
    clear_memory_cache()
    again = SamplingLegIK(robot, small, cache_dir=tmp_path)
    assert not again.loaded_from_cache
    assert again.n_samples == 2000
    clear_memory_cache()
    assert SamplingLegIK(robot, small, cache_dir=tmp_path).loaded_from_cache


def test_numerical_ik_with_ankle_height():
    """With ankle_height > 0 the numerical IK still returns FK(IK(x)) = x (generic URDF frames)."""
    robot = dataclasses.replace(load_robot(), ankle_height=0.06)
    kin_h = RobotKinematics(robot)
    ik = NumericalLegIK(robot, kin_h)
    q = random_limited_q(np.random.default_rng(13), robot, 20, knee_min=0.3)
    q[:, [0, 1, 5]] *= 0.3  # near-walking yaw/roll
    for side in SIDES:
        R, p = kin_h.leg_fk_many(side, q)
        q_ik = ik.solve_many(side, R, p)
        dp, dr = fk_errors(kin_h, side, q_ik, R, p)
        assert dp.max() < 1e-6 and dr.max() < 1e-6
