"""numpy <-> message conversions round-trip, and malformed messages raise MessageError."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import JointState

from heeltoe_model.rotations import quat_from_pitch
from heeltoe_msgs_py import conversions as cv
from heeltoe_msgs_py import plan_messages as pm
from heeltoe_msgs_py.contract import JOINT_NAMES

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@settings(max_examples=50, deadline=None)
@given(st.lists(finite, min_size=36, max_size=36), st.floats(0, 1e5, allow_nan=False), st.randoms(use_true_random=False))
def test_joint_state_round_trip_in_any_order(values, t, rnd) -> None:
    """JointState -> arrays returns the values in JOINT_NAMES order whatever order the message uses."""
    q, dq, tau = (np.array(values[i * 12:(i + 1) * 12]) for i in range(3))
    msg = cv.arrays_to_joint_state(t, q, dq, tau)
    perm = list(range(12))
    rnd.shuffle(perm)
    msg.name = [msg.name[i] for i in perm]
    msg.position = [msg.position[i] for i in perm]
    msg.velocity = [msg.velocity[i] for i in perm]
    msg.effort = [msg.effort[i] for i in perm]
    out = cv.joint_state_to_arrays(msg)
    np.testing.assert_array_equal(out.position, q)
    np.testing.assert_array_equal(out.velocity, dq)
    np.testing.assert_array_equal(out.effort, tau)
    assert abs(out.t - t) < 1e-9


def _js(names, pos, vel=()):
    m = JointState()
    m.name, m.position, m.velocity = list(names), list(pos), list(vel)
    return m


@pytest.mark.parametrize(
    "msg, words",
    [
        (_js(JOINT_NAMES, [0.0] * 11), "positions"),
        (_js(JOINT_NAMES, [0.0] * 12, [0.0] * 3), "velocities"),
        (_js(JOINT_NAMES, [0.0] * 11 + [math.nan]), "non-finite"),
        (_js(JOINT_NAMES, [0.0] * 11 + [math.inf]), "non-finite"),
        (_js(list(JOINT_NAMES[:11]) + ["elbow"], [0.0] * 12), "unknown"),
        (_js(JOINT_NAMES[:11], [0.0] * 11), "missing"),
        (_js(list(JOINT_NAMES) + [JOINT_NAMES[0]], [0.0] * 13), "duplicated"),
    ],
)
def test_malformed_joint_state_raises_one_clear_error(msg, words) -> None:
    """A malformed JointState raises MessageError whose text names what is wrong."""
    with pytest.raises(cv.MessageError, match=words):
        cv.joint_state_to_arrays(msg)


def test_joint_trajectory_round_trip_and_bad_time() -> None:
    """JointTrajectory round-trips positions/velocities/time; non-increasing time and empty are rejected."""
    rng = np.random.default_rng(0)
    t = np.arange(50) * 0.005
    q, dq = rng.normal(size=(50, 12)), rng.normal(size=(50, 12))
    t2, q2, dq2 = pm.joint_trajectory_to_arrays(pm.arrays_to_joint_trajectory(t, q, dq))
    np.testing.assert_allclose(t2, t, atol=1e-9)
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(dq2, dq)
    bad = pm.arrays_to_joint_trajectory(t[::-1].copy(), q, dq)
    with pytest.raises(cv.MessageError, match="not increasing"):
        pm.joint_trajectory_to_arrays(bad)
    empty = pm.arrays_to_joint_trajectory(t[:0], q[:0], dq[:0])
    with pytest.raises(cv.MessageError, match="no points"):
        pm.joint_trajectory_to_arrays(empty)


def test_path_round_trip_keeps_stamps_positions_orientations() -> None:
    """Path stamps each pose with its sample time; positions and xyzw orientations round-trip."""
    t = 0.1 + np.arange(20) * 0.01
    p = np.random.default_rng(1).normal(size=(20, 3))
    quat = np.tile(quat_from_pitch(0.3), (20, 1))
    t2, p2, q2 = pm.path_to_arrays(pm.arrays_to_path(t, p, quat))
    np.testing.assert_allclose(t2, t, atol=1e-9)
    np.testing.assert_array_equal(p2, p)
    np.testing.assert_allclose(q2, quat)


def test_wrench_imu_odometry_point_round_trip() -> None:
    """WrenchStamped, Imu, Odometry and PointStamped round-trip their numbers and frames."""
    w = cv.wrench_to_arrays(cv.arrays_to_wrench(1.5, [1, 2, 3], [4, 5, 6], "l_ankle"), expected_frame="l_ankle")
    assert w.frame_id == "l_ankle" and w.t == 1.5
    np.testing.assert_array_equal(w.force, [1, 2, 3])
    np.testing.assert_array_equal(w.torque, [4, 5, 6])
    with pytest.raises(cv.MessageError, match="frame_id"):
        cv.wrench_to_arrays(cv.arrays_to_wrench(0, [0, 0, 1], [0, 0, 0], "r_ankle"), expected_frame="l_ankle")
    with pytest.raises(cv.MessageError, match="non-finite"):
        cv.wrench_to_arrays(cv.arrays_to_wrench(0, [0, math.nan, 1], [0, 0, 0], "l_ankle"))
    imu = cv.imu_to_arrays(cv.arrays_to_imu(2.0, [0, 0, 0, 1], [0.1, 0.2, 0.3], [0, 0, 9.81]))
    assert imu.t == 2.0
    np.testing.assert_array_equal(imu.linear_acceleration, [0, 0, 9.81])
    od = cv.odometry_to_arrays(cv.arrays_to_odometry(3.0, [1, 2, 3], [0, 0, 0, 1], [0.5, 0, 0], [0, 0, 0.1]))
    np.testing.assert_array_equal(od.position, [1, 2, 3])
    np.testing.assert_array_equal(od.linear_velocity, [0.5, 0, 0])
    t, p = cv.point_stamped_to_array(cv.point_stamped(4.0, [0.1, 0.2]))
    assert t == 4.0
    np.testing.assert_array_equal(p, [0.1, 0.2, 0.0])


def test_footsteps_marker_array_has_one_marker_per_shape() -> None:
    """Footprints, support polygons and the ZMP line each become a marker in their namespace."""
    rect = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    arr = pm.footsteps_marker_array([rect, rect], [rect], np.zeros((5, 2)))
    ns = [m.ns for m in arr.markers[1:]]
    assert ns == ["footprints", "footprints", "support_polygons", "zmp"]
    assert len(arr.markers[1].points) == 5  # closed
