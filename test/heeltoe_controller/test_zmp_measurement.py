"""Measured ZMP from the ankle force-torque sensors (thesis 6.2, eq. 6.1-6.2 fixed)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heeltoe_controller.zmp_measurement import (
    ZmpMeasurementError,
    ankle_poses_from_kinematics,
    foot_cop,
    measure_zmp,
)
from heeltoe_msgs_py.types import Wrench

I3 = np.eye(3)
W_HALF = 0.115  # [m] half the stance width


def _w(f, tau=(0.0, 0.0, 0.0)) -> Wrench:
    return Wrench(force=np.array(f, dtype=float), torque=np.array(tau, dtype=float))


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


FLAT = {"l_": (I3, np.array([0.3, W_HALF, 0.0])), "r_": (I3, np.array([0.0, -W_HALF, 0.0]))}


def test_both_feet_loaded_symmetrically_give_the_midpoint():
    """392.4 N on each flat foot, no torque: the ZMP is halfway between the ankles (0.15, 0)."""
    m = measure_zmp({"l_": _w([0, 0, 392.4]), "r_": _w([0, 0, 392.4])}, FLAT, 20.0)
    assert m is not None
    assert np.allclose(m.zmp, [0.15, 0.0], atol=1e-12)
    assert m.total_force_z == pytest.approx(784.8)


def test_one_foot_with_torque_puts_the_cop_by_hand():
    """Left foot 784.8 N with τ = (-15.696, -39.24, 0) N m about its ankle (0.3, 0.115, 0) and
    the right foot unloaded: p = (0.3 + 39.24/784.8, 0.115 - 15.696/784.8) = (0.35, 0.095)."""
    m = measure_zmp({"l_": _w([0, 0, 784.8], [-15.696, -39.24, 0]), "r_": _w([0, 0, 0])}, FLAT, 20.0)
    assert m is not None
    assert np.allclose(m.zmp, [0.35, 0.095], atol=1e-12)
    assert set(m.cop) == {"l_"}


def test_toe_edge_contact_of_a_pitched_foot():
    """A foot pitched 0.3 rad heel-up stands on its toe edge (ξ = 0.112 m ahead of the ankle):
    the ankle is 0.112 sin 0.3 = 33.1 mm up and 0.112 cos 0.3 behind the edge.  A vertical
    600 N through the edge, read in the pitched ankle frame, gives the edge (x_a + 0.1070, y_a)."""
    theta, xi = 0.3, 0.112
    R = _rot_y(theta)
    a = np.array([1.0, W_HALF, xi * math.sin(theta)])
    edge = a + R @ np.array([xi, 0.0, 0.0])
    assert edge[2] == pytest.approx(0.0, abs=1e-15)
    f_world = np.array([0.0, 0.0, 600.0])
    tau_world = np.cross(edge - a, f_world)
    w = _w(R.T @ f_world, R.T @ tau_world)  # what the sensor in the ankle frame reads
    m = measure_zmp({"l_": w}, {"l_": (R, a)}, 20.0)
    assert m is not None
    assert m.zmp == pytest.approx([1.0 + xi * math.cos(theta), W_HALF], abs=1e-12)
    assert xi * math.cos(theta) == pytest.approx(0.10700, abs=1e-5)


def test_toe_edge_with_friction_force_still_lands_on_the_edge():
    """A ground force with a horizontal (friction) part through the toe edge also gives the edge:
    the a_z f_x term of the general formula removes the lever of the raised ankle."""
    theta, xi = 0.3, 0.112
    R = _rot_y(theta)
    a = np.array([0.0, 0.0, xi * math.sin(theta)])
    edge = a + R @ np.array([xi, 0.0, 0.0])
    f_world = np.array([80.0, -15.0, 500.0])
    tau_world = np.cross(edge - a, f_world)
    cop, fz = foot_cop(R.T @ f_world, R.T @ tau_world, R, a)
    assert fz == pytest.approx(500.0)
    assert cop == pytest.approx(edge[:2], abs=1e-12)


def test_both_feet_unloaded_is_undefined():
    """No foot above the threshold (1 N and 0 N, and a foot pulled up) -> None, not a number."""
    assert measure_zmp({"l_": _w([0, 0, 1.0], [0.5, 0.5, 0]), "r_": _w([0, 0, 0.0])}, FLAT, 20.0) is None
    assert measure_zmp({"l_": _w([0, 0, -300.0]), "r_": _w([0, 0, 1e-300], [1.0, 1.0, 0.0])}, FLAT, 20.0) is None


def test_a_foot_below_the_threshold_does_not_count():
    """19 N on the left (threshold 20 N) is ignored: the ZMP is the right foot's CoP."""
    m = measure_zmp({"l_": _w([0, 0, 19.0], [5.0, 5.0, 0]), "r_": _w([0, 0, 700.0])}, FLAT, 20.0)
    assert m is not None
    assert np.allclose(m.zmp, FLAT["r_"][1][:2])
    assert set(m.cop) == {"r_"} and m.force_z["l_"] == pytest.approx(19.0)


def test_threshold_must_be_positive():
    """A threshold <= 0 would admit divisions by ~0: refused by name."""
    with pytest.raises(ZmpMeasurementError, match="contact_force_threshold"):
        measure_zmp({"l_": _w([0, 0, 100.0])}, FLAT, 0.0)


@settings(max_examples=50, deadline=None)
@given(
    fx=st.floats(-100, 100), fy=st.floats(-100, 100), fz=st.floats(50, 900),
    tx=st.floats(-30, 30), ty=st.floats(-30, 30), z=st.floats(0.0, 0.1),
)
def test_flat_foot_case_is_eq_6_1_up_to_the_sign_convention(fx, fy, fz, tx, ty, z):
    """With R = I and the ankle z above the ground, p - a = (-(τ_y + z F_x), τ_x - z F_y) / F_z:
    eq. (6.1) with both relative terms negated (module docstring)."""
    a = np.array([0.2, -0.1, z])
    cop, _ = foot_cop(np.array([fx, fy, fz]), np.array([tx, ty, 0.3]), I3, a)
    thesis_x = ty / fz + z * fx / fz  # eq. (6.1) as printed
    thesis_y = -tx / fz + z * fy / fz
    assert cop[0] - a[0] == pytest.approx(-thesis_x, abs=1e-12)
    assert cop[1] - a[1] == pytest.approx(-thesis_y, abs=1e-12)


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 100_000))
def test_weighted_cops_equal_the_zmp_of_the_total_wrench(seed):
    """The F_z-weighted mean of the per-foot CoPs equals the point where the total ground wrench
    about it has no horizontal moment, for random foot poses and wrenches."""
    rng = np.random.default_rng(seed)
    wrenches, poses = {}, {}
    f_tot, tau_o = np.zeros(3), np.zeros(3)
    for side in ("l_", "r_"):
        R = _rot_z(rng.uniform(-0.3, 0.3)) @ _rot_y(rng.uniform(-0.5, 0.5))
        p = np.array([rng.uniform(-1, 1), rng.uniform(-0.3, 0.3), rng.uniform(0.0, 0.1)])
        f = np.array([rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(100, 600)])
        tau = rng.uniform(-20, 20, 3)
        wrenches[side] = _w(R.T @ f, R.T @ tau)
        poses[side] = (R, p)
        f_tot += f
        tau_o += tau + np.cross(p, f)
    m = measure_zmp(wrenches, poses, 20.0)
    assert m is not None
    # the total moment about (px, py, 0) must have zero x, y components
    pz = np.array([m.zmp[0], m.zmp[1], 0.0])
    tau_p = tau_o - np.cross(pz, f_tot)
    assert np.allclose(tau_p[:2], 0.0, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(yaw=st.floats(-1.0, 1.0), pitch=st.floats(-0.6, 0.6))
def test_cop_does_not_depend_on_the_frame_the_sensor_reports_in(yaw, pitch):
    """The same physical wrench expressed in differently rotated ankle frames gives one CoP."""
    a = np.array([0.1, 0.05, 0.04])
    f = np.array([20.0, -10.0, 400.0])
    tau = np.array([3.0, -8.0, 1.0])
    ref, _ = foot_cop(f, tau, I3, a)
    R = _rot_z(yaw) @ _rot_y(pitch)
    cop, _ = foot_cop(R.T @ f, R.T @ tau, R, a)
    assert np.allclose(cop, ref, atol=1e-12)


def test_ankle_poses_from_leg_kinematics_in_the_stand_pose(robot):
    """Stand pose at h = 0.55 m with the base at (1, 0, 0.55): ankles at (1, ±0.115, 0), flat."""
    from heeltoe_model.kinematics import RobotKinematics
    from heeltoe_model.robot import stand_pose

    poses = ankle_poses_from_kinematics(
        RobotKinematics(robot), stand_pose(robot, 0.55), I3, np.array([1.0, 0.0, 0.55]), robot.ankle_height
    )
    assert np.allclose(poses["l_"][1], [1.0, W_HALF, 0.0], atol=1e-12)
    assert np.allclose(poses["r_"][1], [1.0, -W_HALF, 0.0], atol=1e-12)
    assert np.allclose(poses["l_"][0], I3, atol=1e-12)
