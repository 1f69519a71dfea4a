"""heeltoe_model.rotations: the one quaternion / rotation-matrix conversion, against closed
forms and each other (scalar vs vectorised paths bit for bit)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heeltoe_model.rotations import (
    RotationError,
    quat_from_matrix,
    quat_from_matrix_many,
    quat_from_pitch,
    quat_wxyz_to_xyzw,
    quat_xyzw_to_wxyz,
    rotate,
    rotation_matrices_from_quat,
    rotation_matrix_from_quat,
)


def _quats(n: int, seed: int = 3) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_matrix_of_a_pitch_quaternion_is_the_closed_form():
    """q = (0, sin(a/2), 0, cos(a/2)) is R_y(a): +x turns towards -z (REP-103)."""
    a = 0.7
    R = rotation_matrix_from_quat([0.0, math.sin(a / 2), 0.0, math.cos(a / 2)])
    np.testing.assert_allclose(R, [[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]], atol=1e-15)


def test_the_vectorised_paths_are_the_scalar_ones_bit_for_bit_and_round_trip():
    """rotation_matrices_from_quat == rotation_matrix_from_quat per row and quat_from_matrix_many ==
    quat_from_matrix per row, exactly; quat(R(q)) = ±q with w >= 0 (1e-15); every branch of
    Shepperd's method is hit (w, x, y, z largest)."""
    q = _quats(400)
    q[:4] = np.eye(4)[[3, 0, 1, 2]]  # identity, 180 deg about x, y, z
    R = rotation_matrices_from_quat(q)
    for k in range(q.shape[0]):
        assert np.array_equal(R[k], rotation_matrix_from_quat(q[k]))
    back = quat_from_matrix_many(R)
    for k in range(q.shape[0]):
        assert np.array_equal(back[k], quat_from_matrix(R[k]))
    sign = np.where(q[:, 3] < 0.0, -1.0, 1.0)[:, None]
    np.testing.assert_allclose(back, q * sign, atol=1e-15)
    assert np.all(back[:, 3] >= 0.0)
    largest = np.argmax(np.abs(q), axis=1)
    assert set(largest.tolist()) == {0, 1, 2, 3}


def test_rotate_is_the_matrix_of_the_axis_angle_quaternion():
    """exp([θ a]×) R = R(q(a, θ)) R for a random axis and angle; a zero vector leaves R as is."""
    rng = np.random.default_rng(5)
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    th = 1.1
    R0 = rotation_matrix_from_quat(_quats(1)[0])
    q = np.r_[math.sin(th / 2) * a, math.cos(th / 2)]
    np.testing.assert_allclose(rotate(th * a, R0), rotation_matrix_from_quat(q) @ R0, atol=1e-14)
    assert rotate(np.zeros(3), R0) is R0


@pytest.mark.parametrize("bad", [(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0)])
def test_a_quaternion_without_rotation_is_refused_naming_it(bad):
    with pytest.raises(RotationError, match=r"has no rotation \(norm"):
        rotation_matrix_from_quat(bad)
    with pytest.raises(RotationError, match="has no rotation"):
        rotation_matrices_from_quat(np.array([[0.0, 0.0, 0.0, 1.0], bad]))


def test_quaternion_order_conversions_agree_with_pinocchio() -> None:
    """Arrays are xyzw; wxyz conversion feeds pinocchio.Quaternion(w, x, y, z) the same rotation."""
    import pinocchio as pin

    q = quat_from_pitch(0.7)
    R = rotation_matrix_from_quat(q)
    w, x, y, z = quat_xyzw_to_wxyz(q)
    np.testing.assert_allclose(pin.Quaternion(w, x, y, z).toRotationMatrix(), R, atol=1e-12)
    np.testing.assert_allclose(pin.XYZQUATToSE3(np.r_[0, 0, 0, q]).rotation, R, atol=1e-12)
    np.testing.assert_allclose(quat_wxyz_to_xyzw(quat_xyzw_to_wxyz(q)), q)
    # a pitch about +y turns +x towards -z (REP-103)
    np.testing.assert_allclose(R @ [1, 0, 0], [math.cos(0.7), 0, -math.sin(0.7)], atol=1e-12)
