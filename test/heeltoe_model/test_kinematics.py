"""Tests of heeltoe_model.kinematics: closed-form leg FK/Jacobian vs Pinocchio, frames in
odom, COM, and the whole-body ZMP (eq. 2.1-2.2 on the URDF's mass distribution)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.leg_geometry import KinematicsError, LegGeometry
from heeltoe_model.robot import GRAVITY, stand_pose
from heeltoe_model.rotations import quat_from_matrix_many, quat_xyzw_to_wxyz, rotation_angle_between, rotation_matrix_from_quat


@pytest.fixture(scope="module")
def kin_ankle(robot):
    """A variant with the ankle 5 cm above the sole (ankle_height > 0)."""
    return RobotKinematics(dataclasses.replace(robot, ankle_height=0.05))


def random_leg_q(rng: np.random.Generator, robot, n: int) -> np.ndarray:
    lo, hi = robot.joint_position_bounds()
    return rng.uniform(lo[:6], hi[:6], (n, 6))


def random_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


@pytest.mark.parametrize("side", ["l_", "r_"])
@pytest.mark.parametrize("variant", ["thesis", "ankle_height"])
def test_closed_form_leg_fk_equals_pinocchio(robot, kin, kin_ankle, side, variant):
    """The closed-form sole pose in base_link equals Pinocchio's for random joints."""
    k = kin if variant == "thesis" else kin_ankle
    rng = np.random.default_rng(1)
    for q in random_leg_q(rng, robot, 200):
        R, p = k.leg_fk(side, q)
        R_pin, p_pin = k.leg_fk_pinocchio(side, q)
        np.testing.assert_allclose(p, p_pin, atol=1e-12)
        np.testing.assert_allclose(R, R_pin, atol=1e-12)


@pytest.mark.parametrize("side", ["l_", "r_"])
def test_leg_fk_many_equals_scalar(robot, kin_ankle, side):
    """The vectorised leg FK equals the scalar one sample by sample."""
    q = random_leg_q(np.random.default_rng(2), robot, 64)
    R, p = kin_ankle.leg_fk_many(side, q)
    for i in range(len(q)):
        Ri, pi = kin_ankle.leg_fk(side, q[i])
        np.testing.assert_allclose(R[i], Ri, atol=1e-14)
        np.testing.assert_allclose(p[i], pi, atol=1e-14)


@pytest.mark.parametrize("variant", ["thesis", "ankle_height"])
def test_closed_form_jacobian_equals_pinocchio(robot, kin, kin_ankle, variant):
    """The closed-form 6x6 sole Jacobian equals Pinocchio's LOCAL_WORLD_ALIGNED one."""
    k = kin if variant == "thesis" else kin_ankle
    q = random_leg_q(np.random.default_rng(3), robot, 50)
    for side in ("l_", "r_"):
        J_many = k.leg_jacobian_many(side, q)
        for i in range(len(q)):
            np.testing.assert_allclose(J_many[i], k.leg_jacobian(side, q[i]), atol=1e-12)


def test_zero_pose_sole_is_under_the_hip(robot, kin):
    """With all joints zero the soles lie leg_length + ankle_height under the hip points, flat."""
    for side in ("l_", "r_"):
        R, p = kin.leg_fk(side, np.zeros(6))
        np.testing.assert_allclose(R, np.eye(3), atol=1e-15)
        np.testing.assert_allclose(p, robot.hip_offsets[side] - [0, 0, robot.stand_trunk_height()], atol=1e-15)


def test_negative_hip_pitch_swings_the_leg_forward(kin):
    """REP-103 sign convention: hip_pitch < 0 moves the sole forward (+x), knee > 0 backward."""
    _, p_fwd = kin.leg_fk("l_", [0, 0, -0.3, 0, 0, 0])
    _, p_knee = kin.leg_fk("l_", [0, 0, 0, 0.3, 0, 0])
    R_toe_up, _ = kin.leg_fk("l_", [0, 0, 0, 0, -0.3, 0])
    assert p_fwd[0] > 0.1
    assert p_knee[0] < -0.05
    assert R_toe_up[2, 0] > 0.0  # the foot's x axis points up: toe up


def test_frame_poses_compose_base_pose_and_leg_fk(robot, kin):
    """A sole's pose in odom is the base pose (x, y, z, w quaternion) composed with the leg FK."""
    rng = np.random.default_rng(4)
    lo, hi = robot.joint_position_bounds()
    for _ in range(30):
        q12 = rng.uniform(lo, hi)
        pos = rng.uniform(-1, 1, 3)
        quat = random_quat(rng)
        Rb = rotation_matrix_from_quat(quat)
        poses = kin.frame_poses(pos, quat, q12)
        np.testing.assert_allclose(poses["base_link"][0], Rb, atol=1e-12)
        np.testing.assert_allclose(poses["base_link"][1], pos, atol=1e-12)
        for side, sl in (("l_", slice(0, 6)), ("r_", slice(6, 12))):
            R, p = kin.leg_fk(side, q12[sl])
            np.testing.assert_allclose(poses[side + "sole"][0], Rb @ R, atol=1e-12)
            np.testing.assert_allclose(poses[side + "sole"][1], pos + Rb @ p, atol=1e-12)
            R1, p1 = kin.frame_pose(side + "toe", pos, quat, q12)
            np.testing.assert_allclose(p1, pos + Rb @ (p + R @ [robot.toe_offset, 0, 0]), atol=1e-12)


def test_pinocchio_quaternion_order_is_handled(kin):
    """A base rotation of +90° about z turns the left hip (y > 0) to -x: xyzw order is right."""
    quat = np.array([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)])  # x, y, z, w
    _, p = kin.frame_pose("l_hip", np.zeros(3), quat, np.zeros(12))
    np.testing.assert_allclose(p, [-0.115, 0.0, 0.0], atol=1e-12)
    # and the one place w comes first agrees
    w, x, y, z = quat_xyzw_to_wxyz(quat)
    R_pin = pin.Quaternion(w, x, y, z).toRotationMatrix()
    np.testing.assert_allclose(R_pin, rotation_matrix_from_quat(quat), atol=1e-15)


def test_frame_jacobian_matches_finite_differences(robot, kin):
    """The odom frame Jacobian's joint columns equal central differences of the frame pose."""
    rng = np.random.default_rng(5)
    lo, hi = robot.joint_position_bounds()
    q12 = rng.uniform(0.5 * lo, 0.5 * hi)
    pos, quat = rng.uniform(-1, 1, 3), random_quat(rng)
    for frame in ("r_toe", "l_knee", "l_heel"):
        J = kin.frame_jacobian(frame, pos, quat, q12)
        h = 1e-6
        for j in range(12):
            dq = np.zeros(12)
            dq[j] = h
            Rp, pp = kin.frame_pose(frame, pos, quat, q12 + dq)
            Rm, pm = kin.frame_pose(frame, pos, quat, q12 - dq)
            col = kin.joint_v_index[j]
            np.testing.assert_allclose(J[:3, col], (pp - pm) / (2 * h), atol=1e-8)
            W = (Rp - Rm) / (2 * h) @ kin.frame_pose(frame, pos, quat, q12)[0].T
            np.testing.assert_allclose(J[3:, col], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-8)


def test_total_mass_and_zero_pose_com(robot, kin):
    """Total mass is robot.total_mass and the zero-pose COM is the closed-form mass average."""
    assert kin.total_mass == pytest.approx(robot.total_mass, abs=1e-12)
    m = robot.link_masses
    lt, ls = robot.thigh_length, robot.shank_length
    foot_x = 0.5 * (robot.heel_offset + robot.toe_offset)
    foot_z = -(lt + ls) - robot.ankle_height + 0.5 * robot.foot_thickness
    leg_x = m["foot"] * foot_x
    leg_z = m["thigh"] * (-lt / 2) + m["shank"] * (-lt - ls / 2) + m["ankle_pitch"] * (-lt - ls) + m["foot"] * foot_z
    expect = np.array([2 * leg_x, 0.0, 2 * leg_z]) / robot.total_mass + np.array(robot.trunk_com_offset) * (
        robot.trunk_mass / robot.total_mass
    )
    base = np.array([0.3, -0.2, 0.7])
    np.testing.assert_allclose(kin.com(base, [0, 0, 0, 1], np.zeros(12)), base + expect, atol=1e-12)


def test_bad_inputs_raise_kinematics_error(kin):
    """Unknown sides/frames, wrong shapes and zero quaternions raise KinematicsError naming them."""
    with pytest.raises(KinematicsError, match="side"):
        kin.leg_fk("x_", np.zeros(6))
    with pytest.raises(KinematicsError, match="frame 'l_foot'"):
        kin.frame_pose("l_foot", np.zeros(3), [0, 0, 0, 1], np.zeros(12))
    with pytest.raises(KinematicsError, match="q12 has shape"):
        kin.configuration(np.zeros(3), [0, 0, 0, 1], np.zeros(11))
    with pytest.raises(KinematicsError, match="zero norm"):
        kin.configuration(np.zeros(3), [0, 0, 0, 0], np.zeros(12))
    with pytest.raises(KinematicsError, match="expected \\(N, 6\\)"):
        kin.leg_fk_many("l_", np.zeros(6))


def test_quat_from_matrix_many_equals_pinocchio():
    """Vectorised matrix->quaternion equals Pinocchio's (up to sign) and has w >= 0."""
    rng = np.random.default_rng(6)
    Rs = np.array([rotation_matrix_from_quat(random_quat(rng)) for _ in range(500)])
    # include the branch cases: 180° rotations about each axis
    Rs = np.concatenate([Rs, [np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]])
    q = quat_from_matrix_many(Rs)
    assert np.all(q[:, 3] >= 0.0)
    for Ri, qi in zip(Rs, q):
        np.testing.assert_allclose(rotation_matrix_from_quat(qi), Ri, atol=1e-12)


@settings(derandomize=True, max_examples=50, deadline=None)
@given(st.floats(-3.1, 3.1), st.lists(st.floats(-1, 1), min_size=3, max_size=3))
def test_rotation_angle_between_recovers_the_angle(angle, axis):
    """rotation_angle_between(R, R·Rot(axis, a)) = |a| for any axis and a in (-π, π)."""
    u = np.asarray(axis)
    if np.linalg.norm(u) < 1e-3:
        u = np.array([0.0, 0.0, 1.0])
    R0 = pin.utils.rpyToMatrix(0.3, -0.2, 1.0)
    R1 = R0 @ pin.exp3(u / np.linalg.norm(u) * angle)
    assert rotation_angle_between(R0, R1) == pytest.approx(abs(angle), abs=1e-9)


# ---- whole-body ZMP ----------------------------------------------------------------------
def _upright(n: int) -> np.ndarray:
    return np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))


def test_whole_body_zmp_of_a_static_pose_is_the_com_projection(robot, kin):
    """Standing still, the multi-body ZMP is the ground projection of the total COM at every sample."""
    t = np.linspace(0.0, 1.0, 21)
    q = np.tile(stand_pose(robot, 0.55), (21, 1))
    q[:, 2] -= 0.2  # lean the legs: COM moves off the base's vertical
    pos = np.tile([0.1, 0.05, 0.55], (21, 1))
    zmp = kin.whole_body_zmp(t, pos, _upright(21), q)
    com = kin.com(pos[0], [0, 0, 0, 1], q[0])
    np.testing.assert_allclose(zmp, np.tile(com[:2], (21, 1)), atol=1e-10)


def test_whole_body_zmp_of_a_rigid_translation_is_eq_2_1(robot, kin):
    """A rigid body translating with acceleration a has ZMP x = c_x - c_z a_x / (a_z + g) (eq. 2.1)."""
    t = np.linspace(0.0, 1.0, 201)
    ax, ay, az = 0.8, -0.3, 0.5
    pos = np.stack([0.5 * ax * t**2, 0.1 + 0.5 * ay * t**2, 0.55 + 0.5 * az * t**2], axis=1)
    q = np.tile(stand_pose(robot, 0.55), (len(t), 1))
    zmp = kin.whole_body_zmp(t, pos, _upright(len(t)), q)
    c = np.array([kin.com(p, [0, 0, 0, 1], q[0]) for p in pos])
    np.testing.assert_allclose(zmp[:, 0], c[:, 0] - c[:, 2] * ax / (az + GRAVITY), atol=1e-8)
    np.testing.assert_allclose(zmp[:, 1], c[:, 1] - c[:, 2] * ay / (az + GRAVITY), atol=1e-8)


def test_whole_body_zmp_matches_pinocchio_with_exact_velocities(robot, kin):
    """The finite-differenced ZMP equals the ZMP of the contact wrench from Pinocchio's inverse
    dynamics (RNEA free-flyer wrench) with analytic v, a, for a moving, rotating base."""
    n = 401
    t = np.linspace(0.0, 2.0, n)
    q0 = stand_pose(robot, 0.55)
    A = np.array([0.05, 0.08, 0.3, 0.3, 0.3, 0.08] * 2)
    w = np.linspace(1.0, 3.0, 12)
    ph = np.linspace(0.0, 2.0, 12)
    arg = np.outer(t, w) + ph
    q, dq, ddq = q0 + A * np.sin(arg), A * w * np.cos(arg), -A * w * w * np.sin(arg)
    pos = np.stack([0.3 * t, 0.05 * np.sin(2 * t), 0.55 + 0.02 * np.sin(3 * t)], axis=1)
    dpos = np.stack([0.3 + 0 * t, 0.1 * np.cos(2 * t), 0.06 * np.cos(3 * t)], axis=1)
    ddpos = np.stack([0 * t, -0.2 * np.sin(2 * t), -0.18 * np.sin(3 * t)], axis=1)
    yaw, dyaw, ddyaw = 0.2 * np.sin(t), 0.2 * np.cos(t), -0.2 * np.sin(t)
    pit, dpit, ddpit = 0.1 * np.sin(2 * t), 0.2 * np.cos(2 * t), -0.4 * np.sin(2 * t)
    quat = np.empty((n, 4))
    ref = np.empty((n, 2))
    model, data = kin.model, kin.data
    for i in range(n):
        R = pin.utils.rpyToMatrix(0.0, pit[i], yaw[i])  # Rz(yaw) Ry(pitch)
        qq = pin.Quaternion(R)
        quat[i] = [qq.x, qq.y, qq.z, qq.w]
        ey = np.array([-math.sin(yaw[i]), math.cos(yaw[i]), 0.0])
        dey = np.array([-math.cos(yaw[i]), -math.sin(yaw[i]), 0.0]) * dyaw[i]
        om = np.array([0.0, 0.0, dyaw[i]]) + ey * dpit[i]
        dom = np.array([0.0, 0.0, ddyaw[i]]) + dey * dpit[i] + ey * ddpit[i]
        v, a = np.zeros(model.nv), np.zeros(model.nv)
        vb, wb = R.T @ dpos[i], R.T @ om
        v[:3], v[3:6], v[kin.joint_v_index] = vb, wb, dq[i]
        a[:3], a[3:6], a[kin.joint_v_index] = R.T @ ddpos[i] - np.cross(wb, vb), R.T @ dom, ddq[i]
        # independent of zmp_from_momentum_rate: the free-flyer wrench of the inverse dynamics
        # (RNEA with gravity) is the total contact wrench, in the base frame about its origin
        tau = pin.rnea(model, data, kin.configuration(pos[i], quat[i], q[i]), v, a)[:6]
        f_odom = R @ tau[:3]
        m_odom = np.cross(pos[i], f_odom) + R @ tau[3:]
        ref[i] = [-m_odom[1] / f_odom[2], m_odom[0] / f_odom[2]]
    zmp = kin.whole_body_zmp(t, pos, quat, q)
    np.testing.assert_allclose(zmp[3:-3], ref[3:-3], atol=2e-6)
    np.testing.assert_allclose(zmp, ref, atol=5e-4)  # one-sided differences at the ends


def test_whole_body_zmp_rejects_bad_input(kin):
    """Mismatched lengths and non-increasing times raise KinematicsError."""
    t = np.array([0.0, 0.1, 0.2])
    with pytest.raises(KinematicsError, match="samples"):
        kin.whole_body_zmp(t, np.zeros((4, 3)), _upright(3), np.zeros((3, 12)))
    with pytest.raises(KinematicsError, match="increasing"):
        kin.whole_body_zmp([0.0, 0.2, 0.1], np.zeros((3, 3)), _upright(3), np.zeros((3, 12)))


def test_leg_geometry_hip_points(robot):
    """LegGeometry's hip points are robot.hip_offsets."""
    g = LegGeometry.from_robot(robot)
    for side in ("l_", "r_"):
        np.testing.assert_allclose(g.hip_point(side), robot.hip_offsets[side])


def _whole_body_zmp_np_gradient(kin, t, pos, quat, q):
    """The batched whole-body ZMP as written before the prepared evaluator (np.gradient on
    (N, K) columns, centroidal_batched, zmp_from_momentum_rate): its bit-for-bit reference."""
    from heeltoe_model.centroidal import centroidal_batched, zmp_from_momentum_rate
    from heeltoe_model.whole_body_zmp import continuous_quaternions, omega_from_quat_rate

    quat = continuous_quaternions(np.asarray(quat, dtype=float))
    d_all = np.gradient(np.concatenate([pos, quat, q], axis=1), t, axis=0, edge_order=2)
    dpos, dquat, dqj = d_all[:, :3], d_all[:, 3:7], np.ascontiguousarray(d_all[:, 7:])
    com, ang = centroidal_batched(kin._tree, kin.total_mass, pos, quat, q, dpos, omega_from_quat_rate(quat, dquat), dqj)
    d1 = np.gradient(np.concatenate([com, ang], axis=1), t, axis=0, edge_order=2)
    return zmp_from_momentum_rate(kin.total_mass, com, np.gradient(d1[:, :3], t, axis=0, edge_order=2), d1[:, 3:])


@pytest.mark.parametrize("grid", ["rounded", "uniform"])
def test_whole_body_zmp_evaluator_is_bit_identical(kin, grid):
    """whole_body_zmp and its prepared evaluator (one grid and orientation, many motions) equal
    the np.gradient formulation bit for bit, upright and with a tilted, yawing, sign-flipping
    trunk quaternion."""
    n = 400
    t = np.arange(n) * 0.005 if grid == "rounded" else np.arange(n) * 0.25
    rng = np.random.default_rng(26)
    roll, yaw = 0.05 * np.sin(3.0 * t), 0.4 * np.sin(t)
    quat = np.column_stack([np.sin(roll / 2) * np.cos(yaw / 2), np.sin(roll / 2) * np.sin(yaw / 2),
                            np.cos(roll / 2) * np.sin(yaw / 2), np.cos(roll / 2) * np.cos(yaw / 2)])
    quat[::7] *= -1.0
    for orientation in (_upright(n), quat):
        evaluate = kin.whole_body_zmp_evaluator(t, orientation)
        for _ in range(2):
            pos = np.column_stack([0.2 * t, 0.02 * np.sin(5 * t), 0.7 + 0.01 * np.sin(rng.uniform(1.0, 2.0) * t)])
            q = 0.3 * np.sin(np.outer(t, rng.uniform(0.5, 3.0, 12)) + rng.uniform(0.0, 1.0, 12))
            ref = _whole_body_zmp_np_gradient(kin, t, pos, orientation, q)
            assert np.array_equal(kin.whole_body_zmp(t, pos, orientation, q), ref)
            assert np.array_equal(evaluate(pos, q), ref)
    with pytest.raises(KinematicsError, match="samples"):
        kin.whole_body_zmp_evaluator(t, _upright(n - 1))
