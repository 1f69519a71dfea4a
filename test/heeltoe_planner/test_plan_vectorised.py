"""The closed-form batched pieces of the planner (issue #13 item 4) against the general code they
replaced: eq. (6.13) by the hip-decoupled solve vs a 6x6 LU of the leg Jacobian, the FK check vs
LegGeometry.fk_many, the contiguous phase selections vs np.flatnonzero."""

from __future__ import annotations

import numpy as np
import pytest

from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import load_robot
from heeltoe_planner.plan_joints import KNEE_SINGULAR, _fk_errors, _joint_velocities
from heeltoe_planner.swing import phase_selections

ROBOT = load_robot()
KIN = RobotKinematics(ROBOT)
RNG = np.random.default_rng(13)


@pytest.mark.parametrize("side", ["l_", "r_"])
def test_decoupled_joint_velocities_equal_the_lu_solve(side):
    n = 4000
    q = RNG.uniform(-0.6, 0.6, (n, 6))
    q[:, 3] = RNG.uniform(KNEE_SINGULAR, 1.6, n)
    twist = RNG.normal(size=(n, 6))
    ref = np.linalg.solve(KIN.leg_jacobian_many(side, q), twist[..., None])[..., 0]
    got = _joint_velocities(KIN, side, q, twist)
    assert np.max(np.abs(got - ref) / (1.0 + np.abs(ref))) < 1e-11
    # near the straight knee: the damped inverse, as before
    q[:10, 3] = 0.5 * KNEE_SINGULAR
    from heeltoe_model.joint_velocities import damped_inverse_solve

    near = _joint_velocities(KIN, side, q[:10], twist[:10])
    assert np.array_equal(near, damped_inverse_solve(KIN.leg_jacobian_many(side, q[:10]), twist[:10]))


@pytest.mark.parametrize("side", ["l_", "r_"])
def test_fk_errors_equal_the_fk_many_check(side):
    n = 3000
    q = RNG.uniform(-0.6, 0.6, (n, 6))
    R, p = KIN.geometry.fk_many(side, q + RNG.normal(0.0, 1e-3, q.shape))
    R_fk, p_fk = KIN.geometry.fk_many(side, q)
    dp_ref = np.linalg.norm(p_fk - p, axis=1)
    M = np.einsum("nji,njk->nik", R_fk, R)
    c = 0.5 * (M[:, 0, 0] + M[:, 1, 1] + M[:, 2, 2] - 1.0)
    s = 0.5 * np.linalg.norm(np.stack([M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]], 1), axis=1)
    dp, dr = _fk_errors(KIN, side, q, R, p)
    assert np.max(np.abs(dp - dp_ref)) < 1e-15
    assert np.max(np.abs(dr - np.arctan2(s, c))) < 1e-15
    dp0, dr0 = _fk_errors(KIN, side, q, R_fk, p_fk)  # an exact target: rounding only
    assert np.max(dp0) < 1e-15 and np.max(dr0) < 1e-15


def test_phase_selections_are_the_samples_of_each_phase():
    idx = np.sort(RNG.integers(0, 9, 500))
    idx[idx == 4] = 5  # a phase without samples
    for sorted_idx in (idx, RNG.permutation(idx)):
        sel = phase_selections(sorted_idx, 10)
        for k in range(10):
            want = np.flatnonzero(sorted_idx == k)
            if want.size == 0:
                assert sel[k] is None
            else:
                assert np.array_equal(np.arange(sorted_idx.size)[sel[k]], want)
