"""Tests of heeltoe_model.joint_velocities (thesis 6.5, eq. 6.12-6.13)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heeltoe_model.inverse_kinematics import AnalyticLegIK
from heeltoe_model.joint_velocities import (
    damped_inverse_solve,
    leg_joint_velocities,
    leg_joint_velocities_many,
    sole_twist_from_poses,
)
from heeltoe_model.leg_geometry import KinematicsError
from heeltoe_model.rotations import rot_y_many

SIDES = ("l_", "r_")


def swing_trajectory(robot, side, n=401, duration=1.0):
    """A smooth swing-like sole motion relative to base_link with its exact twist.

    x: -0.25 -> +0.25 m (cosine), z: lifted by 0.05 sin(π s), pitch: +0.5 rad (heel up) -> -0.5 rad
    (toe up), small lateral sway; returns t, R, p, twist [v, ω].
    """
    t = np.linspace(0.0, duration, n)
    s = t / duration
    ds = 1.0 / duration
    hip = robot.hip_offsets[side]
    x = -0.25 * np.cos(math.pi * s)
    dx = 0.25 * math.pi * np.sin(math.pi * s) * ds
    z = -0.56 + 0.05 * np.sin(math.pi * s)
    dz = 0.05 * math.pi * np.cos(math.pi * s) * ds
    y = hip[1] + 0.01 * np.sin(2 * math.pi * s)
    dy = 0.02 * math.pi * np.cos(2 * math.pi * s) * ds
    pitch = 0.5 * np.cos(math.pi * s)
    dpitch = -0.5 * math.pi * np.sin(math.pi * s) * ds
    p = np.stack([x, y, z], axis=1)
    R = rot_y_many(pitch)
    twist = np.zeros((n, 6))
    twist[:, 0], twist[:, 1], twist[:, 2] = dx, dy, dz
    twist[:, 4] = dpitch
    return t, R, p, twist


@pytest.mark.parametrize("side", SIDES)
def test_joint_velocities_invert_the_jacobian(robot, kin, side):
    """q̇ = J⁻¹ ẋ (eq. 6.13) recovers the joint rates that produced ẋ = J q̇ (eq. 6.12)."""
    rng = np.random.default_rng(21)
    lo, hi = robot.joint_position_bounds()
    for _ in range(100):
        q = rng.uniform(lo[:6], hi[:6])
        q[3] = rng.uniform(0.2, 2.4)  # away from the straight-knee singularity
        dq = rng.normal(size=6)
        xdot = kin.leg_jacobian(side, q) @ dq
        np.testing.assert_allclose(leg_joint_velocities(kin, side, q, xdot), dq, atol=1e-9)


@pytest.mark.parametrize("side", SIDES)
def test_jacobian_matches_finite_differences_of_fk(robot, kin, side):
    """Pinocchio's 6x6 sole Jacobian equals central differences of the leg FK ([ṗ; vee(Ṙ Rᵀ)])."""
    rng = np.random.default_rng(22)
    lo, hi = robot.joint_position_bounds()
    h = 1e-6
    for _ in range(20):
        q = rng.uniform(lo[:6], hi[:6])
        J = kin.leg_jacobian(side, q)
        R0, _ = kin.leg_fk(side, q)
        for j in range(6):
            e = np.zeros(6)
            e[j] = h
            Rp, pp = kin.leg_fk(side, q + e)
            Rm, pm = kin.leg_fk(side, q - e)
            np.testing.assert_allclose(J[:3, j], (pp - pm) / (2 * h), atol=1e-8)
            W = (Rp - Rm) / (2 * h) @ R0.T
            np.testing.assert_allclose(J[3:, j], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-8)


@pytest.mark.parametrize("side", SIDES)
def test_joint_velocities_match_finite_differences_of_an_ik_trajectory(robot, kin, side):
    """Along a swing-like trajectory, eq. (6.13) equals the time derivative of the IK joints within 1 %."""
    t, R, p, twist = swing_trajectory(robot, side)
    q = AnalyticLegIK(robot).solve_many(side, R, p)
    dq_fd = np.gradient(q, t, axis=0, edge_order=2)
    dq = leg_joint_velocities_many(kin, side, q, twist)
    err = np.linalg.norm(dq - dq_fd, axis=1)
    scale = np.linalg.norm(dq_fd, axis=1)
    assert np.all(err <= 0.01 * scale + 1e-6)
    assert scale.max() > 0.5  # the test moves the leg


@pytest.mark.parametrize("side", SIDES)
def test_vectorised_equals_scalar(robot, kin, side):
    """leg_joint_velocities_many equals leg_joint_velocities sample by sample."""
    t, R, p, twist = swing_trajectory(robot, side, n=41)
    q = AnalyticLegIK(robot).solve_many(side, R, p)
    many = leg_joint_velocities_many(kin, side, q, twist)
    for i in range(len(t)):
        np.testing.assert_allclose(many[i], leg_joint_velocities(kin, side, q[i], twist[i]), atol=1e-10)


def test_sole_twist_from_poses_matches_the_exact_twist(robot):
    """Finite-differenced twists of sampled poses equal the analytic twist (interior, 2nd order)."""
    t, R, p, twist = swing_trajectory(robot, "l_", n=801)
    est = sole_twist_from_poses(t, R, p)
    np.testing.assert_allclose(est[1:-1], twist[1:-1], atol=1e-4)
    np.testing.assert_allclose(est, twist, atol=5e-4)


def test_singular_straight_knee_gives_bounded_rates(robot, kin):
    """At the straight-knee singularity the damped inverse returns finite, bounded joint rates."""
    q = np.zeros(6)
    xdot = np.array([0.0, 0.0, -0.1, 0.0, 0.0, 0.0])  # pull the foot away: impossible
    dq = leg_joint_velocities(kin, "l_", q, xdot)
    assert np.all(np.isfinite(dq)) and np.abs(dq).max() < 100.0


def test_damping_is_zero_away_from_singularities():
    """Well-conditioned systems are solved exactly (no damping bias)."""
    rng = np.random.default_rng(23)
    J = rng.normal(size=(10, 6, 6)) + 3 * np.eye(6)
    x = rng.normal(size=(10, 6))
    np.testing.assert_allclose(damped_inverse_solve(J, x), np.linalg.solve(J, x[..., None])[..., 0], atol=1e-12)


def test_bad_shapes_raise(kin):
    """Wrong shapes raise KinematicsError naming the argument."""
    with pytest.raises(KinematicsError, match="v_sole_in_base"):
        leg_joint_velocities(kin, "l_", np.zeros(6), np.zeros(5))
    with pytest.raises(KinematicsError, match="both be \\(N, 6\\)"):
        leg_joint_velocities_many(kin, "l_", np.zeros((3, 6)), np.zeros((2, 6)))
    with pytest.raises(KinematicsError, match="increasing"):
        sole_twist_from_poses([0.0, 0.0, 1.0], np.tile(np.eye(3), (3, 1, 1)), np.zeros((3, 3)))
