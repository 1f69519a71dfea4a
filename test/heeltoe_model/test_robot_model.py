"""The generated URDF is the robot of config/robot.yaml and of the thesis (table 6.1, eq. 2.5-2.7),
as seen by both Pinocchio and PyBullet."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pybullet
import pytest

from heeltoe_model.robot import RobotModelError, load_robot, stand_pose, thesis_sagittal_fk, urdf_path_for
from heeltoe_msgs_py.contract import JOINT_NAMES, SIDES

LINKS = ("hip_yaw_link", "hip_roll_link", "hip", "knee", "ankle_pitch_link", "ankle", "sole", "toe", "heel")


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def pin_model(robot):
    model = pin.buildModelFromUrdf(str(urdf_path_for(robot)), pin.JointModelFreeFlyer())
    return model, model.createData()


@pytest.fixture(scope="module")
def bullet(robot):
    cid = pybullet.connect(pybullet.DIRECT)
    body = pybullet.loadURDF(
        str(urdf_path_for(robot)), flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid
    )
    links, joints = {}, {}
    for j in range(pybullet.getNumJoints(body, physicsClientId=cid)):
        info = pybullet.getJointInfo(body, j, physicsClientId=cid)
        links[info[12].decode()] = j
        joints[info[1].decode()] = j
    yield cid, body, links, joints
    pybullet.disconnect(cid)


def pin_q(model, base_pos, base_quat_xyzw, q12):
    """Pinocchio free-flyer configuration: [x y z qx qy qz qw] (same order as ours) + joints."""
    q = np.zeros(model.nq)
    q[:3] = base_pos
    q[3:7] = base_quat_xyzw
    for name, value in zip(JOINT_NAMES, q12):
        q[model.idx_qs[model.getJointId(name)]] = value
    return q


def link_state(cid, body, link):
    """PyBullet link state: [0] COM position, [4]/[5] the URDF link frame position/orientation."""
    return pybullet.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=cid)


def body_frame(model, name):
    return model.getFrameId(name, pin.FrameType.BODY)


# ---- masses and lengths ----------------------------------------------------------------------
def test_pinocchio_masses_equal_robot_yaml(robot, pin_model):
    """Pinocchio: total 80 kg, trunk 48 kg, 16 kg per leg, each link as in robot.yaml."""
    model, _ = pin_model
    assert robot.total_mass == 80.0 and robot.leg_mass == 16.0
    assert pin.computeTotalMass(model) == pytest.approx(robot.total_mass, abs=1e-12)
    assert model.inertias[model.getJointId("root_joint")].mass == pytest.approx(robot.trunk_mass)
    for side in SIDES:
        leg = sum(model.inertias[model.getJointId(side + j)].mass for j in
                  ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll"))
        assert leg == pytest.approx(robot.leg_mass, abs=1e-12)
        assert model.inertias[model.getJointId(side + "knee")].mass == pytest.approx(robot.link_masses["shank"])
        assert model.inertias[model.getJointId(side + "ankle_roll")].mass == pytest.approx(robot.link_masses["foot"])


def test_pybullet_masses_equal_robot_yaml(robot, bullet):
    """PyBullet: the same 80 kg total, 48 kg trunk and 16 kg per leg (fixed frames massless)."""
    cid, body, links, _ = bullet
    trunk = pybullet.getDynamicsInfo(body, -1, physicsClientId=cid)[0]
    masses = {name: pybullet.getDynamicsInfo(body, j, physicsClientId=cid)[0] for name, j in links.items()}
    assert trunk == pytest.approx(robot.trunk_mass)
    assert trunk + sum(masses.values()) == pytest.approx(robot.total_mass)
    for side in SIDES:
        assert sum(m for n, m in masses.items() if n.startswith(side)) == pytest.approx(robot.leg_mass)
        for frame in ("sole", "toe", "heel"):
            assert masses[side + frame] == 0.0


def test_pinocchio_lengths_equal_robot_yaml(robot, pin_model):
    """Joint placements: hips at ±hip_width/2, knee l_t below the hip, ankle l_s below the knee;
    toe and heel l_f apart at (1-η) l_f and -η l_f."""
    model, _ = pin_model
    for side, sign in (("l_", 1.0), ("r_", -1.0)):
        place = {j: model.jointPlacements[model.getJointId(side + j)].translation for j in
                 ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")}
        np.testing.assert_allclose(place["hip_yaw"], [0.0, sign * robot.hip_width / 2, 0.0], atol=1e-15)
        np.testing.assert_allclose(place["knee"], [0.0, 0.0, -robot.thigh_length], atol=1e-15)
        np.testing.assert_allclose(place["ankle_pitch"], [0.0, 0.0, -robot.shank_length], atol=1e-15)
        for j in ("hip_roll", "hip_pitch", "ankle_roll"):
            np.testing.assert_allclose(place[j], 0.0, atol=1e-15)  # intersecting axes
        toe = model.frames[body_frame(model, side + "toe")].placement.translation
        heel = model.frames[body_frame(model, side + "heel")].placement.translation
        assert toe[0] - heel[0] == pytest.approx(robot.foot_length)
        assert toe[0] == pytest.approx((1 - robot.heel_to_ankle_ratio) * robot.foot_length)
    assert (robot.thigh_length, robot.shank_length, robot.foot_length, robot.foot_width) == (0.35, 0.35, 0.224, 0.147)
    assert robot.hip_width == 0.23


def test_pybullet_foot_box_and_link_lengths(robot, bullet):
    """PyBullet's foot collision box is l_f × u × thickness, and at zero joints the knee/ankle
    link frames are l_t and l_t + l_s below the hip."""
    cid, body, links, _ = bullet
    pybullet.resetBasePositionAndOrientation(body, [0, 0, 0], [0, 0, 0, 1], physicsClientId=cid)
    for side in SIDES:
        shapes = pybullet.getCollisionShapeData(body, links[side + "ankle"], physicsClientId=cid)
        assert len(shapes) == 1 and shapes[0][2] == pybullet.GEOM_BOX
        np.testing.assert_allclose(shapes[0][3], [robot.foot_length, robot.foot_width, robot.foot_thickness])

        def z(name, side=side):
            return link_state(cid, body, links[side + name])[4]

        for j in range(pybullet.getNumJoints(body, physicsClientId=cid)):
            pybullet.resetJointState(body, j, 0.0, physicsClientId=cid)
        hip = np.array(z("hip"))
        assert hip[2] - z("knee")[2] == pytest.approx(robot.thigh_length)
        assert z("knee")[2] - z("ankle")[2] == pytest.approx(robot.shank_length)
        assert abs(hip[1]) == pytest.approx(robot.hip_width / 2)


# ---- thesis eq. 2.5-2.7 -------------------------------------------------------------------------
@pytest.mark.parametrize("side,sign", [("l_", 1.0), ("r_", -1.0)])
def test_pinocchio_sagittal_fk_equals_thesis_eq_2_5_to_2_7(robot, pin_model, side, sign):
    """For 1000 random sagittal configurations, Pinocchio's toe, heel and sole (centre of foot)
    in base_link equal eq. (2.5)-(2.7) with θ = -q (REP-103 pitch) and y mirrored, to 1e-9 m."""
    model, data = pin_model
    rng = np.random.default_rng(31)
    lims = [robot.limit(side + j) for j in ("hip_pitch", "knee", "ankle_pitch")]
    frames = {k: body_frame(model, side + f) for k, f in (("toe", "toe"), ("heel", "heel"), ("cof", "sole"))}
    off = 0 if side == "l_" else 6
    for _ in range(1000):
        qs = [rng.uniform(lim.lower, lim.upper) for lim in lims]
        q12 = np.zeros(12)
        q12[off + 2], q12[off + 3], q12[off + 4] = qs
        pin.framesForwardKinematics(model, data, pin_q(model, np.zeros(3), [0, 0, 0, 1], q12))
        expect = thesis_sagittal_fk(robot, -qs[0], -qs[1], -qs[2], sign)
        for key, fid in frames.items():
            np.testing.assert_allclose(data.oMf[fid].translation, expect[key], atol=1e-9)


# ---- PyBullet == Pinocchio ---------------------------------------------------------------------
def test_pybullet_and_pinocchio_agree_on_every_link_frame(robot, pin_model, bullet):
    """For random joints and random base poses, every URDF link frame position (PyBullet
    getLinkState[4]) equals Pinocchio's within 1e-6 m, and the total COMs agree."""
    model, data = pin_model
    cid, body, links, joints = bullet
    rng = np.random.default_rng(32)
    lo, hi = robot.joint_position_bounds()
    base_inertial = pybullet.getDynamicsInfo(body, -1, physicsClientId=cid)[3:5]
    for _ in range(30):
        q12 = rng.uniform(lo, hi)
        pos = rng.uniform(-1.0, 1.0, 3)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        # PyBullet's base pose is its inertial (COM) frame: link frame ∘ local inertial frame
        com_pos, com_orn = pybullet.multiplyTransforms(pos, quat, *base_inertial)
        pybullet.resetBasePositionAndOrientation(body, com_pos, com_orn, physicsClientId=cid)
        for name, value in zip(JOINT_NAMES, q12):
            pybullet.resetJointState(body, joints[name], value, physicsClientId=cid)
        pin.framesForwardKinematics(model, data, pin_q(model, pos, quat, q12))
        pin.centerOfMass(model, data, pin_q(model, pos, quat, q12))
        total, weighted = 0.0, np.zeros(3)
        m0 = pybullet.getDynamicsInfo(body, -1, physicsClientId=cid)[0]
        total += m0
        weighted += m0 * np.array(pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)[0])
        for side in SIDES:
            for link in LINKS:
                state = link_state(cid, body, links[side + link])
                fid = body_frame(model, side + link)
                np.testing.assert_allclose(state[4], data.oMf[fid].translation, atol=1e-6)
                R_bullet = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                np.testing.assert_allclose(R_bullet, data.oMf[fid].rotation, atol=1e-6)
                m = pybullet.getDynamicsInfo(body, links[side + link], physicsClientId=cid)[0]
                total += m
                weighted += m * np.array(state[0])
        np.testing.assert_allclose(weighted / total, data.com[0], atol=1e-6)


# ---- stand pose ---------------------------------------------------------------------------------
@pytest.mark.parametrize("h", [0.45, 0.5, 0.55, 0.6, 0.65, 0.7])
def test_stand_pose_puts_both_soles_flat_under_the_hips(robot, pin_model, h):
    """stand_pose(robot, h) with base_link at height h: both soles flat on z = 0 under the hips."""
    model, data = pin_model
    q12 = stand_pose(robot, h)
    lo, hi = robot.joint_position_bounds()
    assert np.all(q12 >= lo) and np.all(q12 <= hi)
    pin.framesForwardKinematics(model, data, pin_q(model, [0.0, 0.0, h], [0, 0, 0, 1], q12))
    for side in SIDES:
        M = data.oMf[body_frame(model, side + "sole")]
        np.testing.assert_allclose(M.translation, robot.hip_offsets[side] * [1, 1, 0], atol=1e-12)
        np.testing.assert_allclose(M.rotation, np.eye(3), atol=1e-12)
        for edge in ("toe", "heel"):
            assert data.oMf[body_frame(model, side + edge)].translation[2] == pytest.approx(0.0, abs=1e-12)
    if h < robot.stand_trunk_height():
        assert q12[3] > 0.0  # knees bent forward


def test_stand_pose_out_of_reach_raises(robot):
    """A trunk height above the straight leg raises RobotModelError naming the height."""
    with pytest.raises(RobotModelError, match="trunk_height = 0.75"):
        stand_pose(robot, 0.75)
    assert math.isfinite(stand_pose(robot, robot.stand_trunk_height())[3])
